// tribors-cell: the recognition service of an inspection cell (see firmware/cell.hpp).
//
//   tribors-cell --config /etc/tribors/line1.toml [--check]
//
// Exit codes: 0 clean stop, 1 runtime failure, 2 bad command line or config, 3 bad model or
// calibration. SIGTERM/SIGINT stop within a second; SIGHUP reloads config and model between
// cycles (the running ones stay when the new ones are invalid). Under systemd (Type=notify) it
// reports READY, STATUS once a second and WATCHDOG from the loop.
#include <sched.h>
#include <sys/mman.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <thread>

#include "firmware/cell.hpp"
#include "firmware/cell_config.hpp"
#include "firmware/log.hpp"

namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_reload{false};
tribors::cell::Cell* g_cell = nullptr;

void OnSignal(int sig) {
  if (sig == SIGHUP) {
    g_reload.store(true);
    return;
  }
  g_stop.store(true);
  if (g_cell) g_cell->RequestStop();
}

std::int64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

/// Memory locking, CPU affinity and SCHED_FIFO as the config asks; failures are warnings (the
/// cell still runs, only with less determinism), except that each is named.
void ApplyRealtime(const tribors::cell::RealtimeSettings& rt) {
  using tribors::cell::LogInfo;
  using tribors::cell::LogWarn;
  if (rt.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
      LogWarn("realtime.lock_memory: mlockall failed (%s); running unlocked", std::strerror(errno));
  }
  if (!rt.cpu_affinity.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int cpu : rt.cpu_affinity)
      CPU_SET(cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0)
      LogWarn("realtime.cpu_affinity: sched_setaffinity failed (%s)", std::strerror(errno));
  }
  if (rt.sched_fifo_priority > 0) {
    sched_param sp{};
    sp.sched_priority = rt.sched_fifo_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
      LogWarn("realtime.sched_fifo_priority: SCHED_FIFO %d refused (%s); normal scheduling",
              rt.sched_fifo_priority, std::strerror(errno));
    else
      LogInfo("SCHED_FIFO priority %d", rt.sched_fifo_priority);
  }
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tribors::cell;
  std::string config_path;
  bool check = false;
  CLI::App app{"tribors-cell: finds the part in each camera frame and reports its pose to the PLC"};
  app.add_option("--config", config_path, "cell configuration (TOML)")->required();
  app.add_flag("--check", check, "validate the config, calibration and models, then exit");
  app.set_version_flag("--version", std::string("tribors-cell ") + TRIBORS_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitConfig;
  }

  CellConfig config;
  std::string error;
  if (!LoadCellConfig(config_path, &config, &error)) {
    std::fprintf(stderr, "tribors-cell: %s\n", error.c_str());
    return kExitConfig;
  }
  LogLevel level = LogLevel::kInfo;
  ParseLogLevel(config.log_level, &level);
  SetLogLevel(level);

  // WATCHDOG=1 every WatchdogSec/4 (systemd asks for at least every /2), from the loop and from
  // CellHooks::alive inside a grab: camera control that can block for seconds (reopening, GigE
  // software triggers) runs on other threads, so the longest stretch without a ping is one
  // grab slice (100 ms) or one recognition, and the margin covers a loaded machine.
  std::uint64_t watchdog_us = 0;
  if (sd_watchdog_enabled(0, &watchdog_us) <= 0) watchdog_us = 0;
  std::int64_t last_watchdog = MonotonicNs();
  const auto feed_watchdog = [&](std::int64_t now) {
    if (watchdog_us > 0 &&
        now - last_watchdog >= static_cast<std::int64_t>(watchdog_us) * 1000 / 4) {
      sd_notify(0, "WATCHDOG=1");
      last_watchdog = now;
    }
  };
  CellHooks hooks;
  hooks.alive = [&] { feed_watchdog(MonotonicNs()); };
  Cell cell(config, hooks);
  if (check) {
    const int rc = cell.Check(&error);
    if (rc != kExitOk) {
      std::fprintf(stderr, "tribors-cell: %s\n", error.c_str());
      return rc;
    }
    std::printf("tribors-cell: %s: ok (%zu model(s), camera %s)\n", config_path.c_str(),
                config.model_files.size(), config.camera.uri.c_str());
    return kExitOk;
  }

  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGHUP, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  // A SIGTERM while Start() opens the camera (a GigE camera that does not answer: Aravis' GVCP
  // commands wait 5 x 500 ms each) ends the process 1 s after the signal at the latest; nothing
  // has been published to the PLC yet, and the kernel closes what was opened.
  std::atomic<bool> started{false};
  std::thread start_guard([&] {
    while (!started.load() && !g_stop.load())
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const std::int64_t until = MonotonicNs() + 1'000'000'000;
    while (!started.load() && MonotonicNs() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (started.load()) return;
    LogWarn("stop: the start (camera %s) did not end within 1 s of the signal; exiting",
            config.camera.uri.c_str());
    std::fflush(nullptr);
    _exit(kExitOk);
  });
  const int rc = cell.Start(&error);
  started.store(true);
  start_guard.join();
  if (rc != kExitOk) {
    std::fprintf(stderr, "tribors-cell: %s\n", error.c_str());
    cell.Shutdown();
    return rc;
  }
  g_cell = &cell;
  ApplyRealtime(config.realtime);

  char status[256];
  cell.FormatStatus(status, sizeof status);
  sd_notifyf(0, "READY=1\nSTATUS=%s", status);
  LogInfo("running: camera %s, %zu model(s), trigger %s", config.camera.uri.c_str(),
          config.model_files.size(), ToString(config.trigger));
  std::int64_t last_status = MonotonicNs();

  while (!g_stop.load()) {
    cell.Step();
    if (g_reload.exchange(false)) {
      sd_notify(0, "RELOADING=1");
      CellConfig fresh;
      if (!LoadCellConfig(config_path, &fresh, &error))
        cell.ReloadFailed(error);
      else
        cell.Reload(fresh, &error);
      sd_notify(0, "READY=1");
    }
    const std::int64_t now = MonotonicNs();
    feed_watchdog(now);
    if (now - last_status >= 1000000000LL) {
      cell.FormatStatus(status, sizeof status);
      sd_notifyf(0, "STATUS=%s", status);
      last_status = now;
    }
  }
  sd_notify(0, "STOPPING=1");
  LogInfo("stopping");
  g_cell = nullptr;
  if (!cell.Shutdown()) {
    // A reconnect's camera call still blocks (logged): the servers, GPIO and files are closed,
    // and waiting for Aravis' GVCP timeouts would break the stop within 1 s (and, past
    // TimeoutStopSec, end in SIGKILL). The kernel closes the camera's sockets.
    std::fflush(nullptr);
    _exit(kExitOk);
  }
  return kExitOk;
}
