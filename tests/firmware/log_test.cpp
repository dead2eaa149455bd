// The cell's log lines (firmware/log.cpp) reach a journal whose pipe is full even when a signal
// interrupts the write: tribors-cell's signal handlers have no SA_RESTART, so a SIGHUP or
// SIGTERM during a blocked write made write() fail with EINTR, and the line was dropped.
#include "firmware/log.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>

namespace tribors::cell {
namespace {

std::atomic<int> g_interrupts{0};
void OnUsr1(int) {
  g_interrupts.fetch_add(1);
}

TEST(CellLog, ALineWhoseWriteASignalInterruptsIsWrittenWhole) {
  int fds[2];
  ASSERT_EQ(pipe2(fds, O_CLOEXEC), 0);
  ASSERT_GT(fcntl(fds[1], F_SETPIPE_SZ, 4096), 0);
  const int capacity = fcntl(fds[1], F_GETPIPE_SZ);
  const std::string filler(static_cast<std::size_t>(capacity), 'x');
  ASSERT_EQ(write(fds[1], filler.data(), filler.size()), static_cast<ssize_t>(filler.size()));

  struct sigaction sa {
  }, old{};
  sa.sa_handler = OnUsr1;  // no SA_RESTART, as in tribors-cell's main()
  sigemptyset(&sa.sa_mask);
  ASSERT_EQ(sigaction(SIGUSR1, &sa, &old), 0);
  const int saved_stderr = dup(2);
  ASSERT_GE(saved_stderr, 0);
  ASSERT_EQ(dup2(fds[1], 2), 2);

  // The write below blocks (the pipe is full); a signal interrupts it, then the pipe drains.
  const pthread_t writer = pthread_self();
  std::string drained;
  std::thread other([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    pthread_kill(writer, SIGUSR1);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    char buf[8192];
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (drained.find("end of line") == std::string::npos &&
           std::chrono::steady_clock::now() < end) {
      const int flags = fcntl(fds[0], F_GETFL);
      fcntl(fds[0], F_SETFL, flags | O_NONBLOCK);
      const ssize_t n = read(fds[0], buf, sizeof buf);
      if (n > 0)
        drained.append(buf, static_cast<std::size_t>(n));
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  LogWarn("a line written while the journal is full: %s", "end of line");
  other.join();

  dup2(saved_stderr, 2);
  close(saved_stderr);
  sigaction(SIGUSR1, &old, nullptr);
  close(fds[0]);
  close(fds[1]);
  EXPECT_GE(g_interrupts.load(), 1);
  EXPECT_NE(drained.find("tribors-cell: warning: a line written while the journal is full: end of "
                         "line\n"),
            std::string::npos)
      << "got " << drained.size() - filler.size() << " bytes after the filler";
}

}  // namespace
}  // namespace tribors::cell
