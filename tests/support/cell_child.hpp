#pragma once
/// tribors-cell as a child process for the fault tests (header-only; the test defines
/// TRIBORS_CELL and TRIBORS_CLI, as tests under tests/firmware do): start it with a file-size
/// limit or under a wrapper command, collect its output, signal it; a config text for it; and
/// the checks that a recording it left behind plays up to its last complete frame.

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "drivers/camera/frame_source.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/uri.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/run_command.hpp"

namespace tribors::test {

inline int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

struct ChildOptions {
  std::vector<std::string> prefix;  ///< argv before tribors-cell (e.g. unshare ... sh -c ...)
  long long fsize_limit = -1;       ///< RLIMIT_FSIZE [bytes]; < 0: unlimited
  bool ignore_sigxfsz = true;       ///< SIG_IGN (writes fail with EFBIG) or the default (killed)
};

/// tribors-cell --config CONFIG as a child. Its stdout and stderr go through a pipe (so that
/// RLIMIT_FSIZE does not cut them) into TempDir()/tag.log.
class CellChild {
 public:
  CellChild(const std::string& config, const std::string& tag, const ChildOptions& o = {}) {
    log_ = TempDir() + "/" + tag + ".log";
    std::vector<std::string> args = o.prefix;
    for (const char* a : {TRIBORS_CELL, "--config"})
      args.emplace_back(a);
    args.push_back(config);
    std::vector<char*> argv;
    for (std::string& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) return;
    pid_ = fork();  // only async-signal-safe calls below in the child
    if (pid_ == 0) {
      dup2(fds[1], 1);
      dup2(fds[1], 2);
      if (o.fsize_limit >= 0) {
        const rlimit r{static_cast<rlim_t>(o.fsize_limit), static_cast<rlim_t>(o.fsize_limit)};
        setrlimit(RLIMIT_FSIZE, &r);
      }
      signal(SIGXFSZ, o.ignore_sigxfsz ? SIG_IGN : SIG_DFL);
      execv(argv[0], argv.data());
      _exit(127);
    }
    ::close(fds[1]);
    reader_ = std::thread([this, fd = fds[0]] {
      char buf[4096];
      for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n <= 0) break;
        std::lock_guard<std::mutex> lock(mutex_);
        text_.append(buf, static_cast<std::size_t>(n));
      }
      ::close(fd);
    });
  }
  ~CellChild() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (reader_.joinable()) reader_.join();  // EOF once the child (and its children) are gone
    std::ofstream(log_) << text_;
  }
  CellChild(const CellChild&) = delete;
  CellChild& operator=(const CellChild&) = delete;

  /// Waits up to `timeout_ms`; true once it has exited (exit_code(), term_signal()).
  bool Wait(int timeout_ms) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (!exited_ && std::chrono::steady_clock::now() < end) {
      if (waitpid(pid_, &status_, WNOHANG) == pid_) exited_ = true;
      if (!exited_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return exited_;
  }
  [[nodiscard]] bool running() {
    if (!exited_ && waitpid(pid_, &status_, WNOHANG) == pid_) exited_ = true;
    return !exited_;
  }
  [[nodiscard]] int exit_code() const { return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1; }
  [[nodiscard]] int term_signal() const { return WIFSIGNALED(status_) ? WTERMSIG(status_) : 0; }
  void Signal(int sig) const { kill(pid_, sig); }
  [[nodiscard]] pid_t pid() const { return pid_; }
  /// Its output so far.
  [[nodiscard]] std::string log() {
    std::lock_guard<std::mutex> lock(mutex_);
    return text_;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  int status_ = 0;
  std::string log_;
  std::mutex mutex_;
  std::string text_;
  std::thread reader_;
};

inline std::string CellConfigText(const std::string& uri, const std::string& trigger, int port,
                                  const std::string& record) {
  std::ostringstream o;
  o << "[camera]\nuri = \"" << uri << "\"\ntimeout_ms = 3000\n"
    << "[calibration]\nfile = \"" << DataPath("visp-cube/camera.yaml") << "\"\n"
    << "[model]\nfiles = [\"" << CachedCubeModel() << "\"]\n"
    << "[trigger]\nmode = \"" << trigger << "\"\n"
    << (trigger == "free_run" ? "overwrite_unacknowledged = true\n" : "") << "[modbus]\n"
    << (port > 0 ? "listen_address = \"127.0.0.1\"\nport = " + std::to_string(port) + "\n"
                 : "enabled = false\n")
    << "[gpio]\nbackend = \"none\"\n"
    << "[realtime]\nlock_memory = false\n"
    << "[logging]\nresults = false\n"
    << "[recording]\nframes = \"" << record << "\"\n";
  return o.str();
}

/// What a recording left behind holds: every complete record is a good frame equal to the
/// source recording's frame of the same id; only a cut-off last record may be bad.
struct RecordingCheck {
  std::uint64_t complete = 0, frames = 0, good = 0, exact = 0;
  bool partial_tail = false, count_stale = false, only_tail_bad = true;
  std::string error;
};
inline RecordingCheck CheckRecording(const std::string& path, const std::string& source_path) {
  RecordingCheck k;
  camera::RecordingReader r, source;
  if (r.open(path) != 0) return k.error = r.reason(), k;
  if (source.open(source_path) != 0) return k.error = source.reason(), k;
  k.complete = r.complete_records();
  k.frames = r.frame_count();
  k.count_stale = r.count_stale();
  for (std::uint64_t i = 0; i < r.frame_count(); ++i) {
    const camera::RecordedFrame f = r.frame(i);
    if (f.status != camera::FrameStatus::kOk) {
      const bool tail = i + 1 == r.frame_count() && i == k.complete &&
                        f.status == camera::FrameStatus::kTruncated;
      k.partial_tail = k.partial_tail || tail;
      if (!tail) k.only_tail_bad = false;
      continue;
    }
    ++k.good;
    const camera::RecordedFrame s = source.frame(f.frame_id);
    if (s.status == camera::FrameStatus::kOk &&
        std::memcmp(f.pixels, s.pixels, source.frame_bytes()) == 0)
      ++k.exact;
  }
  return k;
}

/// The replay source plays `path` to its end: the good frames, then a bad-frame error for a
/// cut-off tail, then the end.
inline int PlayedFrames(const std::string& path, int* bad_frames) {
  std::string error;
  std::unique_ptr<camera::FrameSource> src =
      camera::CreateFrameSource("replay:" + path + "?pace=fast", &error);
  if (!src || src->open() != 0) return -1;
  camera::StreamConfig sc;
  if (src->configure(sc, nullptr) != 0 || src->start() != 0) return -1;
  camera::OwnedFrame frame(src->frame_bytes());
  int played = 0;
  *bad_frames = 0;
  for (;;) {
    const int rc = src->grab(frame.slot(), 1000);
    if (rc == 0) {
      ++played;
    } else if (rc == -EBADMSG) {
      ++*bad_frames;
    } else {
      return rc == -ENODATA ? played : -1;
    }
  }
}

/// `tribors recording info`: "good: N" and whether it lists the cut-off frame.
struct InfoRun {
  int exit_code = -1;
  long good = -1;
  bool lists_truncated = false;
  std::string out;
};
inline InfoRun RecordingInfo(const std::string& path) {
  const CommandRun r = Tribors("recording info " + path);
  InfoRun i;
  i.exit_code = r.exit_code;
  i.out = r.out + r.err;
  const std::size_t at = r.out.find("good:");
  if (at != std::string::npos) i.good = std::strtol(r.out.c_str() + at + 5, nullptr, 10);
  i.lists_truncated = r.out.find(": truncated") != std::string::npos;
  return i;
}

inline bool WaitPortOpen(int port, CellChild& child, int timeout_ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < end && child.running()) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    close(fd);
    if (ok) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

inline constexpr std::uint64_t kRecordBytes = camera::RecordBytes(640 * 480);

}  // namespace tribors::test
