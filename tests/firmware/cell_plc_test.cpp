// tribors-cell as a process, with a real Modbus client as the PLC (tools/plc/tribors_plc.py on
// Debian's python3-pymodbus): 100 full trigger handshakes on a replay of the real cube sequence,
// each result equal to `tribors detect` on the same frame; SIGHUP reload, SIGTERM within 1 s;
// config and model errors refused with their exit codes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "firmware/cell.hpp"
#include "tests/support/cell_fixture.hpp"
#include "tests/support/cell_handshake.hpp"
#include "tests/support/run_command.hpp"

namespace tribors::cell {
namespace {

using ::testing::HasSubstr;

constexpr int kCycles = 100;
constexpr double kPosTolMm = 0.01;   // float32 registers, decoded and rounded to 1 um
constexpr double kAngTolDeg = 0.01;  // float32 registers, rounded to 1 mdeg

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Runs `cmd`; stdout and stderr together in `out`.
struct ShellRun {
  int exit_code = -1;
  std::string out;
};
ShellRun Shell(const std::string& cmd) {
  const test::CommandRun r = test::RunCommand(cmd);
  return {r.exit_code, r.out + r.err};
}

int FreePort() {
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

bool PortOpen(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  close(fd);
  return ok;
}

/// tribors-cell running as a child process; stderr and stdout go to files.
class CellProcess {
 public:
  CellProcess(const std::string& config, const std::string& tag) {
    log_ = test::TempDir() + "/" + tag + ".log";
    pid_ = fork();
    if (pid_ == 0) {
      const std::string redirect = log_;
      freopen(redirect.c_str(), "w", stdout);
      dup2(fileno(stdout), 2);
      execl(TRIBORS_CELL, TRIBORS_CELL, "--config", config.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~CellProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  /// Waits up to `timeout_ms` for the exit; the exit code, or -1 (still running / killed).
  int Wait(int timeout_ms) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < end) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return -1;
  }
  void Signal(int sig) { kill(pid_, sig); }
  std::string log() const { return Slurp(log_); }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string log_;
};

std::string Config(const std::string& uri, int port, const std::string& model,
                   const std::string& extra = "") {
  // (an ostringstream: GCC 12's -Wrestrict misfires on long chains of string +)
  std::ostringstream o;
  o << "[camera]\nuri = \"" << uri << "\"\ntimeout_ms = 3000\n"
    << "[calibration]\nfile = \"" << test::DataPath("visp-cube/camera.yaml") << "\"\n"
    << "[model]\nfiles = [\"" << model << "\"]\n"
    << "[recognition]\ntime_budget_ms = 0\n"
    << "[trigger]\nmode = \"modbus\"\n"
    << "[modbus]\nlisten_address = \"127.0.0.1\"\nport = " << port << "\n"
    << "[gpio]\nbackend = \"none\"\n"
    << "[realtime]\nlock_memory = false\n"
    << extra;
  return o.str();
}

void ToEuler(const nlohmann::json& R, double* rx, double* ry, double* rz) {
  const double r00 = R[0], r10 = R[3], r20 = R[6], r21 = R[7], r22 = R[8];
  *ry = std::asin(-r20) * 180 / M_PI;
  *rx = std::atan2(r21, r22) * 180 / M_PI;
  *rz = std::atan2(r10, r00) * 180 / M_PI;
}

TEST(CellPlc, HundredHandshakesEqualDetectOnTheSameFrames) {
  const std::string model = test::CachedCubeModel();
  const std::string rec = test::CubeRecording(0, kCycles);
  ASSERT_FALSE(rec.empty());
  const int port = FreePort();
  const std::string config =
      test::WriteTextFile("plc.toml", Config("replay:" + rec + "?pace=fast", port, model));
  CellProcess cell(config, "plc");
  for (int i = 0; i < 400 && !PortOpen(port); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  ASSERT_TRUE(PortOpen(port)) << cell.log();

  const ShellRun plc =
      Shell("/usr/bin/python3 " + test::SourceDir() + "/tools/plc/tribors_plc.py --port " +
            std::to_string(port) + " --cycles " + std::to_string(kCycles) + " --json ");
  ASSERT_EQ(plc.exit_code, 0) << plc.out << cell.log();

  std::string frames;
  for (int f = 0; f < kCycles; ++f) {
    frames += ' ';
    frames += test::CubeFramePath(f);
  }
  const test::CommandRun det =
      test::RunCommand(std::string(TRIBORS_CLI) + " detect --budget-ms 0 --model " + model +
                       " --camera " + test::DataPath("visp-cube/camera.yaml") + frames);
  ASSERT_EQ(det.exit_code, 0) << det.out << det.err;

  std::vector<nlohmann::json> results, detects;
  std::istringstream a(plc.out), b(det.out);
  for (std::string line; std::getline(a, line);)
    if (!line.empty() && line[0] == '{' && line.find("result_id") != std::string::npos)
      results.push_back(nlohmann::json::parse(line));
  for (std::string line; std::getline(b, line);)
    if (!line.empty()) detects.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(results.size(), static_cast<std::size_t>(kCycles)) << plc.out;
  ASSERT_EQ(detects.size(), static_cast<std::size_t>(kCycles));

  int matches = 0;
  for (int k = 0; k < kCycles; ++k) {
    const nlohmann::json& r = results[k];
    const nlohmann::json& d = detects[k];
    SCOPED_TRACE("frame " + std::to_string(k));
    EXPECT_EQ(r["result_id"].get<int>(), k + 1);
    EXPECT_EQ(r["acquisition_id"].get<int>(), k + 1);
    ASSERT_EQ(r["status"], d["status"]);
    if (d["status"] == "match") {
      ++matches;
      EXPECT_NEAR(r["x_mm"].get<double>(), d["pose"]["t"][0].get<double>() * 1000, kPosTolMm);
      EXPECT_NEAR(r["y_mm"].get<double>(), d["pose"]["t"][1].get<double>() * 1000, kPosTolMm);
      EXPECT_NEAR(r["z_mm"].get<double>(), d["pose"]["t"][2].get<double>() * 1000, kPosTolMm);
      double rx, ry, rz;
      ToEuler(d["pose"]["R"], &rx, &ry, &rz);
      EXPECT_NEAR(r["rx_deg"].get<double>(), rx, kAngTolDeg);
      EXPECT_NEAR(r["ry_deg"].get<double>(), ry, kAngTolDeg);
      EXPECT_NEAR(r["rz_deg"].get<double>(), rz, kAngTolDeg);
      EXPECT_EQ(r["lines_matched"], d["lines_matched"]);
      EXPECT_EQ(r["view_class"], d["view_class"]);
      EXPECT_NEAR(r["score"].get<double>(), d["score"].get<double>(), 1e-4);
      // Input 46 in 1/100 px.
      EXPECT_NEAR(r["pose_sigma_px"].get<double>(), d["vertex_sigma_px"].get<double>(), 0.0051);
      // Input 47 in 1/10 grey level (detect rounds to 1/100).
      EXPECT_NEAR(r["edge_contrast"].get<double>(), d["edge_contrast"].get<double>(), 0.056);
      EXPECT_GT(r["edge_contrast"].get<double>(), 0.0);
    } else {
      EXPECT_EQ(r["reason"], d["reason"]);
    }
  }
  EXPECT_GE(matches, kCycles * 3 / 4);

  // SIGHUP: reload (same config) between cycles; the cell keeps serving.
  cell.Signal(SIGHUP);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(cell.Wait(0), -1) << "tribors-cell exited on SIGHUP";
  EXPECT_TRUE(PortOpen(port));
  // SIGTERM: clean stop within 1 s.
  const auto t0 = std::chrono::steady_clock::now();
  cell.Signal(SIGTERM);
  EXPECT_EQ(cell.Wait(1000), kExitOk) << cell.log();
  const double stop_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(stop_ms, 1000.0);
  EXPECT_THAT(cell.log(), HasSubstr("reload: 1 model(s)"));
}

TEST(CellPlc, ConfigAndModelErrorsAreRefusedWithTheirExitCodes) {
  const std::string model = test::CachedCubeModel();
  {
    const std::string bad = test::WriteTextFile(
        "typo.toml", Config("replay:/x.trrec", 1, model, "[modbus2]\nport = 3\n"));
    CellProcess cell(bad, "typo");
    EXPECT_EQ(cell.Wait(5000), kExitConfig);
    EXPECT_THAT(cell.log(), HasSubstr("typo.toml:"));
    EXPECT_THAT(cell.log(), HasSubstr("modbus2"));
  }
  {
    const std::string bad =
        test::WriteTextFile("nomodel.toml", Config("replay:/x.trrec", 1, "/nonexistent/m.trbm"));
    CellProcess cell(bad, "nomodel");
    EXPECT_EQ(cell.Wait(5000), kExitData);
    EXPECT_THAT(cell.log(), HasSubstr("/nonexistent/m.trbm"));
  }
  {
    const ShellRun r = Shell(std::string(TRIBORS_CELL) + " --config /nonexistent/cell.toml");
    EXPECT_EQ(r.exit_code, kExitConfig);
    EXPECT_THAT(r.out, HasSubstr("/nonexistent/cell.toml"));
  }
  {
    const ShellRun r = Shell(TRIBORS_CELL);
    EXPECT_EQ(r.exit_code, kExitConfig);
    EXPECT_THAT(r.out, HasSubstr("--config"));
  }
}

/// Waits up to `timeout_ms` until the cell's log contains `text`.
bool WaitForLog(CellProcess& cell, const std::string& text, int timeout_ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < end) {
    if (cell.log().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

/// Occurrences of `text` in `s`.
int Count(const std::string& s, const std::string& text) {
  int n = 0;
  for (std::size_t at = s.find(text); at != std::string::npos; at = s.find(text, at + 1))
    ++n;
  return n;
}

TEST(CellPlc, SighupWithAnInvalidConfigOrModelKeepsTheRunningOne) {
  const std::string model = test::CachedCubeModel();
  const std::string rec = test::CubeRecording(0, 20);
  ASSERT_FALSE(rec.empty());
  const int port = FreePort();
  const std::string uri = "replay:" + rec + "?pace=fast&loop=1";
  const std::string good = Config(uri, port, model);
  const std::string config = test::WriteTextFile("reload.toml", good);
  CellProcess cell(config, "reload");
  for (int i = 0; i < 400 && !PortOpen(port); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  ASSERT_TRUE(PortOpen(port)) << cell.log();
  test::PlcClient plc(port);
  ASSERT_TRUE(plc.ok());
  constexpr auto kFault = static_cast<std::uint16_t>(io::ResultCode::kFault);
  constexpr auto kNone = static_cast<std::uint16_t>(io::ErrorCode::kNone);
  constexpr auto kReloadFailed = static_cast<std::uint16_t>(io::ErrorCode::kReloadFailed);
  test::Handshake h = plc.Trigger(10000);
  ASSERT_TRUE(h.ok) << h.what << cell.log();
  EXPECT_NE(h.code, kFault);

  // A config that does not parse: logged with file:line, the running config stays, and the PLC
  // sees error code reload_failed.
  test::WriteTextFile("reload.toml", good + "[recogniton]\ntime_budget_ms = 5\n");
  cell.Signal(SIGHUP);
  ASSERT_TRUE(WaitForLog(cell, "reload failed, keeping the running config: " + config + ":", 5000))
      << cell.log();
  EXPECT_THAT(cell.log(), HasSubstr("recogniton: unknown table"));
  EXPECT_EQ(cell.Wait(0), -1) << "tribors-cell exited on SIGHUP";
  h = plc.Trigger(10000);
  ASSERT_TRUE(h.ok) << h.what << cell.log();
  EXPECT_NE(h.code, kFault);
  EXPECT_EQ(h.error, kReloadFailed);

  // A config that parses but names a model that does not load: the running models stay and the
  // PLC sees error code reload_failed; triggers are still served.
  test::WriteTextFile("reload.toml", Config(uri, port, "/nonexistent/m.trbm"));
  cell.Signal(SIGHUP);
  ASSERT_TRUE(WaitForLog(cell, "/nonexistent/m.trbm", 5000)) << cell.log();
  std::uint16_t regs[46];
  ASSERT_TRUE(plc.WaitStatus(io::reg::kStError, io::reg::kStError, regs, 5000));
  EXPECT_EQ(regs[io::reg::kErrorCode], kReloadFailed);
  EXPECT_EQ(Count(cell.log(), "reload failed, keeping the running config"), 2) << cell.log();
  h = plc.Trigger(10000);
  ASSERT_TRUE(h.ok) << h.what << cell.log();
  EXPECT_NE(h.code, kFault);

  // The good config again: reloaded, the error clears.
  test::WriteTextFile("reload.toml", good);
  cell.Signal(SIGHUP);
  ASSERT_TRUE(WaitForLog(cell, "reload: 1 model(s)", 5000)) << cell.log();
  ASSERT_TRUE(plc.WaitStatus(io::reg::kStError, 0, regs, 5000));
  EXPECT_EQ(regs[io::reg::kErrorCode], kNone);

  // SIGINT stops it cleanly, as SIGTERM does.
  cell.Signal(SIGINT);
  EXPECT_EQ(cell.Wait(1000), kExitOk) << cell.log();
}

TEST(CellPlc, CheckModeAndStartFailuresExitWithTheirCodes) {
  const std::string model = test::CachedCubeModel();
  const std::string rec = test::CubeRecording(0, 3);
  {
    const ShellRun r = Shell(std::string(TRIBORS_CELL) + " --config x.toml --no-such-option");
    EXPECT_EQ(r.exit_code, kExitConfig);
    EXPECT_THAT(r.out, HasSubstr("--no-such-option"));
  }
  {
    // --check: config, calibration, models, a recording or image files as the camera (opened
    // and checked against the calibration) and whether the outputs can be made; neither a
    // camera device nor the network.
    const std::string ok = test::WriteTextFile("check.toml", Config("replay:" + rec, 1, model));
    const ShellRun r = Shell(std::string(TRIBORS_CELL) + " --config " + ok + " --check");
    EXPECT_EQ(r.exit_code, kExitOk) << r.out;
    EXPECT_THAT(r.out, HasSubstr(ok + ": ok (1 model(s), camera replay:" + rec + ")"));
    const std::string dev =
        test::WriteTextFile("check_dev.toml", Config("v4l2:/dev/video99", 1, model));
    EXPECT_EQ(Shell(std::string(TRIBORS_CELL) + " --config " + dev + " --check").exit_code,
              kExitOk);
    const std::string gone =
        test::WriteTextFile("check_gone.toml", Config("replay:/nonexistent.trrec", 1, model));
    const ShellRun g = Shell(std::string(TRIBORS_CELL) + " --config " + gone + " --check");
    EXPECT_EQ(g.exit_code, kExitConfig) << g.out;
    EXPECT_THAT(g.out, HasSubstr(gone + ": camera.uri: /nonexistent.trrec: cannot open"));
    const std::string unwritable = test::WriteTextFile(
        "check_out.toml",
        Config("replay:" + rec, 1, model, "[recording]\nframes = \"/nonexistent/dir/x.trrec\"\n"));
    const ShellRun u = Shell(std::string(TRIBORS_CELL) + " --config " + unwritable + " --check");
    EXPECT_EQ(u.exit_code, kExitConfig) << u.out;
    EXPECT_THAT(u.out, HasSubstr("recording.frames: /nonexistent/dir/x.trrec: its directory "
                                 "/nonexistent/dir does not exist"));
    // Started, the missing recording is a config error too (it was retried forever).
    CellProcess started(gone, "check_gone");
    EXPECT_EQ(started.Wait(10000), kExitConfig);
    EXPECT_THAT(started.log(), HasSubstr("camera.uri: /nonexistent.trrec: cannot open"));
    std::string text = Config("replay:" + rec, 1, model);
    const std::string cal = test::DataPath("visp-cube/camera.yaml");
    text.replace(text.find(cal), cal.size(), test::DataPath("calib/negative_focal.yaml"));
    const std::string bad = test::WriteTextFile("check_calib.toml", text);
    const ShellRun c = Shell(std::string(TRIBORS_CELL) + " --config " + bad + " --check");
    EXPECT_EQ(c.exit_code, kExitData) << c.out;
    EXPECT_THAT(c.out, HasSubstr("negative_focal.yaml"));
    // A region inside the 1280x960 frame but too small once the model's binning by 2 halves it:
    // the config's region (exit 2), not the model (it was exit 3 on model.files).
    const std::string cal2 = test::WriteTextFile(
        "camera_1280x960_check.yaml",
        "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 960\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ 1095.473515, 0., 677.9073988, 0., 1084.1488116, 469.516669, 0., 0., 1. ]\n");
    text = Config("v4l2:/dev/video99", 1, model, "");
    text.replace(text.find(cal), cal.size(), cal2);
    text.replace(text.find("[recognition]\n"), 14, "[recognition]\nregion = [1250, 930, 30, 30]\n");
    const std::string small = test::WriteTextFile("check_region.toml", text);
    const ShellRun s = Shell(std::string(TRIBORS_CELL) + " --config " + small + " --check");
    EXPECT_EQ(s.exit_code, kExitConfig) << s.out;
    EXPECT_THAT(s.out, HasSubstr(small + ": recognition.region: [1250, 930, 30, 30]")) << s.out;
  }
  {
    // The Modbus port is taken: a runtime failure (exit 1) naming the address.
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(listen(fd, 1), 0);
    socklen_t len = sizeof a;
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    const int port = ntohs(a.sin_port);
    const std::string taken =
        test::WriteTextFile("port_taken.toml", Config("replay:" + rec, port, model));
    CellProcess cell(taken, "port_taken");
    EXPECT_EQ(cell.Wait(10000), kExitFailure);
    EXPECT_THAT(cell.log(), HasSubstr("modbus: cannot bind 127.0.0.1:" + std::to_string(port)));
    close(fd);
  }
  {
    // A recording that cannot be created (no such directory) is a config error (exit 2); a full
    // disk is not (cell_disk_full_test).
    const std::string bad_rec = test::WriteTextFile(
        "bad_recording.toml", Config("replay:" + rec, FreePort(), model,
                                     "[recording]\nframes = \"/nonexistent-dir/r.trrec\"\n"));
    CellProcess cell(bad_rec, "bad_recording");
    EXPECT_EQ(cell.Wait(10000), kExitConfig);
    EXPECT_THAT(cell.log(), HasSubstr("recording.frames: "));
    EXPECT_THAT(cell.log(), HasSubstr("/nonexistent-dir/r.trrec"));
  }
  {
    // A GPIO chip that is not there: exit 1 naming it.
    std::string text = Config("replay:" + rec, FreePort(), model);
    const std::string none = "[gpio]\nbackend = \"none\"\n";
    text.replace(text.find(none), none.size(),
                 "[gpio]\nbackend = \"gpiod\"\nchip = \"/dev/tribors-no-such-gpiochip\"\nready = { "
                 "offset = 0 }\n");
    const std::string no_chip = test::WriteTextFile("no_chip.toml", text);
    CellProcess cell(no_chip, "no_chip");
    EXPECT_EQ(cell.Wait(10000), kExitFailure);
    EXPECT_THAT(
        cell.log(),
        HasSubstr("gpio: chip \"/dev/tribors-no-such-gpiochip\": No such file or directory"));
  }
}

}  // namespace
}  // namespace tribors::cell
