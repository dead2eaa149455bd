#include "firmware/cell_config.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/support/test_paths.hpp"

namespace tribors::cell {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// The smallest valid configuration (3 required keys); tests append to it or replace parts.
constexpr const char* kMinimal = R"([camera]
uri = "v4l2:/dev/video0"
[calibration]
file = "cam.yaml"
[model]
files = ["a.trbm"]
)";

bool Parse(const std::string& text, CellConfig* config, std::string* error) {
  return ParseCellConfig(text, "t.toml", "/cfg", config, error);
}

// Parses `text`, expecting failure; returns the message.
std::string Error(const std::string& text) {
  CellConfig config;
  std::string error;
  EXPECT_FALSE(Parse(text, &config, &error)) << text;
  return error;
}

std::string Root() {
  return std::filesystem::path(test::SourceDir()).lexically_normal().string();
}

TEST(CellConfig, TriggerSourceNames) {
  EXPECT_STREQ(ToString(TriggerSource::kFreeRun), "free_run");
  EXPECT_STREQ(ToString(TriggerSource::kModbus), "modbus");
  EXPECT_STREQ(ToString(TriggerSource::kGpio), "gpio");
  EXPECT_STREQ(ToString(TriggerSource::kCamera), "camera");
}

TEST(CellConfig, MinimalGetsDefaults) {
  CellConfig c;
  std::string error;
  ASSERT_TRUE(Parse(kMinimal, &c, &error)) << error;
  const CellConfig d;
  EXPECT_EQ(c.path, "t.toml");
  EXPECT_EQ(c.camera.uri, "v4l2:/dev/video0");
  EXPECT_EQ(c.camera.exposure_us, d.camera.exposure_us);
  EXPECT_EQ(c.camera.gain_db, d.camera.gain_db);
  EXPECT_EQ(c.camera.buffer_count, 4);
  EXPECT_EQ(c.camera.timeout_ms, 1000);
  EXPECT_EQ(c.camera.reconnect_initial_ms, 200);
  EXPECT_EQ(c.camera.reconnect_max_ms, 5000);
  EXPECT_EQ(c.calibration_file, "/cfg/cam.yaml");
  ASSERT_EQ(c.model_files.size(), 1U);
  EXPECT_EQ(c.model_files[0], "/cfg/a.trbm");
  EXPECT_EQ(c.start_job, 0);
  EXPECT_EQ(c.recognition.time_budget_ms, 25);
  EXPECT_EQ(c.recognition.search_segments, 80);
  EXPECT_EQ(c.recognition.max_hypotheses, 256);
  EXPECT_EQ(c.recognition.stall_hypotheses, 48);
  EXPECT_EQ(c.recognition.batch_triplets, d.recognition.batch_triplets);
  EXPECT_EQ(c.recognition.matches_per_triplet, 3);
  EXPECT_EQ(c.recognition.max_segments, 2048);
  EXPECT_EQ(c.recognition.min_matched, -1);
  EXPECT_EQ(c.recognition.min_explained, -1);
  EXPECT_EQ(c.recognition.max_residual_px, -1);
  EXPECT_EQ(c.recognition.min_matched_share, 0.6);
  EXPECT_EQ(c.recognition.fitted_edges_evidence, 0.95);
  EXPECT_EQ(c.recognition.fitted_edges_tight_evidence, 0.8);
  EXPECT_EQ(c.recognition.fitted_edges_tight_residual_px, 0.6);
  EXPECT_EQ(c.recognition.confident_score, 0.65);
  EXPECT_EQ(c.recognition.confident_evidence, 0.9);
  EXPECT_EQ(c.recognition.confident_matched_share, 0.75);
  EXPECT_EQ(c.recognition.confident_min_matched, 6);
  EXPECT_EQ(c.recognition.distance_margin, 0.1);
  EXPECT_EQ(c.recognition.min_matched_share_tight, 0.5);
  EXPECT_EQ(c.recognition.min_evidence, RecognizerOptions{}.min_evidence);
  EXPECT_EQ(c.recognition.min_evidence_tight, 0.6);
  EXPECT_EQ(c.recognition.min_evidence_tight_matched, 5);
  EXPECT_EQ(c.recognition.start_tilt_rings, 3);
  EXPECT_EQ(c.recognition.max_continuation, RecognizerOptions{}.max_continuation);
  EXPECT_EQ(c.recognition.min_evidence_margin, 0.3);
  EXPECT_EQ(c.trigger, TriggerSource::kFreeRun);
  EXPECT_FALSE(c.overwrite_unacknowledged);
  EXPECT_TRUE(c.modbus_enabled);
  EXPECT_EQ(c.modbus.listen_address, "127.0.0.1");
  EXPECT_EQ(c.modbus.port, 1502);
  EXPECT_EQ(c.modbus.word_order, io::WordOrder::kHighFirst);
  EXPECT_EQ(c.modbus.job_count, 1);
  EXPECT_EQ(c.gpio.backend, "none");
  EXPECT_FALSE(c.gpio.trigger.connected());
  EXPECT_EQ(c.camera_to_cell_R, d.camera_to_cell_R);
  EXPECT_EQ(c.camera_to_cell_t, d.camera_to_cell_t);
  EXPECT_TRUE(c.realtime.cpu_affinity.empty());
  EXPECT_EQ(c.realtime.sched_fifo_priority, 0);
  EXPECT_TRUE(c.realtime.lock_memory);
  EXPECT_EQ(c.log_level, "info");
  EXPECT_TRUE(c.log_results);
  EXPECT_EQ(c.record_frames, "");
  EXPECT_EQ(c.record_features, "");
  EXPECT_EQ(c.record_max_frames, 0);
  EXPECT_EQ(c.overlay_dir, "");
  EXPECT_EQ(c.overlay_every, 1);
  EXPECT_EQ(c.record_select, SaveSelect::kAll);
  EXPECT_EQ(c.overlay_select, SaveSelect::kAll);
}

TEST(CellConfig, ExampleConfigsParse) {
  for (const char* name : {"demo.toml", "cell-gige.toml", "cell-v4l2.toml"}) {
    CellConfig c;
    std::string error;
    EXPECT_TRUE(LoadCellConfig(test::SourceDir() + "/config/" + name, &c, &error))
        << name << ": " << error;
  }
}

TEST(CellConfig, DemoConfigResolvesAgainstConfigDir) {
  CellConfig c;
  std::string error;
  ASSERT_TRUE(LoadCellConfig(test::SourceDir() + "/config/demo.toml", &c, &error)) << error;
  const std::string root = Root();
  EXPECT_EQ(c.camera.uri, "replay:" + root + "/out/demo/cube.trrec?pace=recorded&loop=0");
  EXPECT_EQ(c.calibration_file, root + "/tests/data/visp-cube/camera.yaml");
  EXPECT_TRUE(std::filesystem::exists(c.calibration_file)) << c.calibration_file;
  ASSERT_EQ(c.model_files.size(), 1U);
  EXPECT_EQ(c.model_files[0], root + "/out/demo/cube.trbm");
  EXPECT_EQ(c.overlay_dir, root + "/out/demo/cell-overlays");
  EXPECT_EQ(c.trigger, TriggerSource::kModbus);
  EXPECT_TRUE(c.modbus_enabled);
  EXPECT_EQ(c.modbus.listen_address, "127.0.0.1");
  EXPECT_EQ(c.modbus.port, 1502);
  EXPECT_EQ(c.gpio.backend, "none");
  EXPECT_EQ(c.recognition.time_budget_ms, 25);
  EXPECT_EQ(c.record_frames, "");
}

TEST(CellConfig, ProductionExamples) {
  CellConfig g;
  std::string error;
  ASSERT_TRUE(LoadCellConfig(test::SourceDir() + "/config/cell-gige.toml", &g, &error)) << error;
  EXPECT_THAT(g.camera.uri, StartsWith("gige:"));
  EXPECT_EQ(g.trigger, TriggerSource::kGpio);
  EXPECT_EQ(g.gpio.backend, "gpiod");
  EXPECT_TRUE(g.gpio.trigger.connected());
  EXPECT_GT(g.gpio.debounce_us, 0);
  EXPECT_FALSE(g.gpio.outputs[static_cast<int>(io::GpioOutput::kReady)].name.empty());
  EXPECT_EQ(g.modbus.listen_address, "0.0.0.0");
  EXPECT_FALSE(g.modbus.allowed_clients.empty());
  EXPECT_FALSE(g.realtime.cpu_affinity.empty());
  EXPECT_GT(g.realtime.sched_fifo_priority, 0);
  EXPECT_EQ(g.record_frames, "");
  EXPECT_EQ(g.modbus.job_count, static_cast<int>(g.model_files.size()));

  CellConfig v;
  ASSERT_TRUE(LoadCellConfig(test::SourceDir() + "/config/cell-v4l2.toml", &v, &error)) << error;
  EXPECT_THAT(v.camera.uri, StartsWith("v4l2:/dev/"));
  EXPECT_EQ(v.trigger, TriggerSource::kFreeRun);
  EXPECT_EQ(v.gpio.backend, "none");
  // What the service writes lies where its unit lets it write (ProtectSystem=strict).
  EXPECT_THAT(v.record_frames, StartsWith("/var/lib/tribors/"));
  EXPECT_THAT(v.overlay_dir, StartsWith("/var/lib/tribors/"));
}

TEST(CellConfig, FullConfigValues) {
  const std::string text = std::string(kMinimal) + R"(
[recognition]
time_budget_ms = 12.5
search_segments = 100
min_matched = 6
min_explained = 0.4
[trigger]
mode = "gpio"
overwrite_unacknowledged = true
[modbus]
enabled = true
listen_address = "0.0.0.0"
port = 5020
allowed_clients = ["192.168.0.10", "10.0.0.0/24"]
word_order = "low_first"
unit_id = 1
[gpio]
backend = "gpiod"
chip = "gpiochip1"
trigger = { offset = 17, active_low = true }
trigger_edge = "falling"
debounce_us = 2500
pulse_ms = 40
ready = { name = "READY" }
fault = { offset = 3 }
[cell.camera_to_cell]
R = [0, -1, 0, 1, 0, 0, 0, 0, 1]
t = [0.1, -0.2, 1.5]
[realtime]
cpu_affinity = [2, 3]
sched_fifo_priority = 50
lock_memory = false
[logging]
level = "debug"
results = false
[recording]
frames = "rec/run.trrec"
features = "/var/log/tribors/features.jsonl"
max_frames = 1000
select = "rejects"
[overlay]
dir = "overlays/"
every = 10
select = "rejects"
)";
  CellConfig c;
  std::string error;
  ASSERT_TRUE(Parse(text, &c, &error)) << error;
  EXPECT_EQ(c.recognition.time_budget_ms, 12.5);
  EXPECT_EQ(c.recognition.search_segments, 100);
  EXPECT_EQ(c.recognition.min_matched, 6);
  EXPECT_EQ(c.recognition.min_explained, 0.4);
  EXPECT_EQ(c.trigger, TriggerSource::kGpio);
  EXPECT_TRUE(c.overwrite_unacknowledged);
  EXPECT_EQ(c.modbus.port, 5020);
  ASSERT_EQ(c.modbus.allowed_clients.size(), 2U);
  EXPECT_EQ(c.modbus.allowed_clients[1], "10.0.0.0/24");
  EXPECT_EQ(c.modbus.word_order, io::WordOrder::kLowFirst);
  EXPECT_EQ(c.modbus.unit_id, 1);
  EXPECT_EQ(c.gpio.backend, "gpiod");
  EXPECT_EQ(c.gpio.chip, "gpiochip1");
  EXPECT_EQ(c.gpio.trigger.offset, 17);
  EXPECT_TRUE(c.gpio.trigger.active_low);
  EXPECT_EQ(c.gpio.trigger_edge, io::GpioEdge::kFalling);
  EXPECT_EQ(c.gpio.debounce_us, 2500);
  EXPECT_EQ(c.gpio.pulse_ms, 40);
  EXPECT_EQ(c.gpio.outputs[static_cast<int>(io::GpioOutput::kReady)].name, "READY");
  EXPECT_EQ(c.gpio.outputs[static_cast<int>(io::GpioOutput::kFault)].offset, 3);
  EXPECT_FALSE(c.gpio.outputs[static_cast<int>(io::GpioOutput::kPass)].connected());
  EXPECT_EQ(c.camera_to_cell_R, (std::array<double, 9>{0, -1, 0, 1, 0, 0, 0, 0, 1}));
  EXPECT_EQ(c.camera_to_cell_t, (std::array<double, 3>{0.1, -0.2, 1.5}));
  EXPECT_EQ(c.realtime.cpu_affinity, (std::vector<int>{2, 3}));
  EXPECT_EQ(c.realtime.sched_fifo_priority, 50);
  EXPECT_FALSE(c.realtime.lock_memory);
  EXPECT_EQ(c.log_level, "debug");
  EXPECT_FALSE(c.log_results);
  EXPECT_EQ(c.record_frames, "/cfg/rec/run.trrec");
  EXPECT_EQ(c.record_features, "/var/log/tribors/features.jsonl");
  EXPECT_EQ(c.record_max_frames, 1000);
  EXPECT_EQ(c.overlay_dir, "/cfg/overlays/");
  EXPECT_EQ(c.overlay_every, 10);
  EXPECT_EQ(c.record_select, SaveSelect::kRejects);
  EXPECT_EQ(c.overlay_select, SaveSelect::kRejects);
}

TEST(CellConfig, RelativePathsResolveAgainstTheConfigDir) {
  const std::string text = R"([camera]
uri = "replay:../rec/run.trrec?pace=fast&loop=1"
[calibration]
file = "/etc/tribors/cam.yaml"
[model]
files = ["a.trbm", "./sub/../b.trbm", "/abs/c.trbm"]
job = 2
)";
  CellConfig c;
  std::string error;
  ASSERT_TRUE(ParseCellConfig(text, "t.toml", "/etc/tribors/line1", &c, &error)) << error;
  EXPECT_EQ(c.camera.uri, "replay:/etc/tribors/rec/run.trrec?pace=fast&loop=1");
  EXPECT_EQ(c.calibration_file, "/etc/tribors/cam.yaml");
  ASSERT_EQ(c.model_files.size(), 3U);
  EXPECT_EQ(c.model_files[0], "/etc/tribors/line1/a.trbm");
  EXPECT_EQ(c.model_files[1], "/etc/tribors/line1/b.trbm");
  EXPECT_EQ(c.model_files[2], "/abs/c.trbm");
  EXPECT_EQ(c.start_job, 2);
  EXPECT_EQ(c.modbus.job_count, 3);
}

// The cell must not write what it reads: a recording opened over the replayed file, a model or
// the calibration truncates a file that is memory-mapped (a SIGBUS mid-cycle), so the config is
// refused, naming the key and the file. The paths are compared after resolving them.
TEST(CellConfig, RecordingOverAFileTheCellReadsIsRefused) {
  const auto with_models = [](const std::string& files) {
    return "[camera]\nuri = \"replay:/d/run.trrec?pace=fast\"\n[calibration]\nfile = "
           "\"cam.yaml\"\n[model]\nfiles = " +
           files + "\n[recording]\n";
  };
  const std::string base = with_models(R"(["a.trbm", "b.trbm"])");
  EXPECT_EQ(Error(base + "frames = \"/d/x/../run.trrec\"\n"),
            "t.toml:8: recording.frames: \"/d/x/../run.trrec\" is the replay camera's recording "
            "(camera.uri); writing it would truncate what the cell reads");
  // Two jobs write b.job0.trbm and b.job1.trbm, not b.trbm; the job-0 log of "log.trbm" is
  // "log.job0.trbm", here a model (it was checked by its literal name, and the cell ended in a
  // SIGBUS with both models cut to 128 bytes).
  CellConfig two;
  std::string why;
  EXPECT_TRUE(Parse(base + "features = \"b.trbm\"\n", &two, &why)) << why;
  const std::string jobs = with_models(R"(["log.job0.trbm", "b.trbm"])");
  EXPECT_EQ(Error(jobs + "features = \"log.trbm\"\n"),
            "t.toml:8: recording.features: \"/cfg/log.job0.trbm\" (the log of job 0) is a model "
            "file (model.files); writing it would truncate what the cell reads");
  EXPECT_EQ(Error(base + "frames = \"/cfg/cam.yaml\"\n"),
            "t.toml:8: recording.frames: \"/cfg/cam.yaml\" is the calibration file "
            "(calibration.file); writing it would truncate what the cell reads");
  EXPECT_EQ(Error(base + "frames = \"/d/out.job1.trfl\"\nfeatures = \"/d/out.trfl\"\n"),
            "t.toml:9: recording.features: \"/d/out.job1.trfl\" (the log of job 1) is also "
            "recording.frames");
  CellConfig c;
  std::string error;
  EXPECT_TRUE(Parse(base + "frames = \"/d/out.trrec\"\nfeatures = \"/d/out.trfl\"\n", &c, &error))
      << error;
}

// The config file itself (read again at a reload), a hard link to a model (the same file under
// another name), the image of an images: camera and a .pgm among the files of its directory or
// pattern are inputs too; each was overwritten by a cell whose --check had passed.
TEST(CellConfig, RecordingOverTheConfigALinkOrTheImagesCamerasFilesIsRefused) {
  const std::string dir = test::TempDir() + "/cfg-inputs";
  std::filesystem::create_directories(dir + "/seq");
  std::ofstream(dir + "/m.trbm") << "model";
  std::filesystem::remove(dir + "/link.trbm");
  std::filesystem::create_hard_link(dir + "/m.trbm", dir + "/link.trbm");
  auto load = [&](const std::string& uri, const std::string& recording) {
    const std::string path = dir + "/cell.toml";
    std::ofstream(path) << "[camera]\nuri = \"" << uri
                        << "\"\n[calibration]\nfile = \"cam.yaml\"\n[model]\nfiles = "
                           "[\"m.trbm\"]\n[recording]\n"
                        << recording << "\n";
    CellConfig c;
    std::string error;
    EXPECT_FALSE(LoadCellConfig(path, &c, &error)) << recording;
    return error;
  };
  EXPECT_NE(load("v4l2:/dev/video0", "frames = \"cell.toml\"").find("is this configuration file"),
            std::string::npos);
  EXPECT_NE(load("v4l2:/dev/video0", "frames = \"link.trbm\"").find("is a model file"),
            std::string::npos);
  EXPECT_NE(load("images:" + dir + "/seq/a.pgm?loop=1", "frames = \"seq/a.pgm\"")
                .find("is the images camera's image (camera.uri)"),
            std::string::npos);
  EXPECT_NE(load("images:" + dir + "/seq", "frames = \"seq/run.pgm\"")
                .find("lies among the images camera's .pgm files (camera.uri)"),
            std::string::npos);
  EXPECT_NE(load("images:" + dir + "/seq/img%04d.pgm", "frames = \"seq/img0003.pgm\"")
                .find("lies among the images camera's .pgm files"),
            std::string::npos);
  // A recording beside the images (another extension) is fine.
  const std::string path = dir + "/ok.toml";
  std::ofstream(path) << "[camera]\nuri = \"images:" << dir
                      << "/seq\"\n[calibration]\nfile = \"cam.yaml\"\n[model]\nfiles = "
                         "[\"m.trbm\"]\n[recording]\nframes = \"seq/run.trrec\"\n";
  CellConfig c;
  std::string error;
  EXPECT_TRUE(LoadCellConfig(path, &c, &error)) << error;
}

// Settings that were accepted and then did something other than written: a wired GPIO trigger
// in another trigger mode (never read), a grab timeout no frame can meet, an idle timeout that
// drops a polling PLC, a fractional edge count, more clients than the server takes.
TEST(CellConfig, SettingsThatWouldNotDoWhatTheySayAreRefused) {
  const std::string min = "[calibration]\nfile = \"cam.yaml\"\n[model]\nfiles = [\"a.trbm\"]\n";
  EXPECT_EQ(Error(min + "[camera]\nuri = \"v4l2:/dev/video0\"\n[gpio]\nbackend = \"gpiod\"\n" +
                  "trigger = { offset = 5 }\n"),
            "t.toml:9: gpio.trigger: a trigger line, but trigger.mode = \"free_run\" does not use "
            "it (set trigger.mode = \"gpio\", or remove gpio.trigger)");
  EXPECT_EQ(Error(min + "[camera]\nuri = \"v4l2:/dev/video0\"\nexposure_us = 5000000\n" +
                  "timeout_ms = 100\n"),
            "t.toml:8: camera.timeout_ms: 100 ms is not longer than exposure_us (5000 ms): every "
            "frame would time out");
  EXPECT_EQ(Error(min + "[camera]\nuri = \"v4l2:/dev/video0\"\nframe_rate_hz = 0.5\n" +
                  "timeout_ms = 1000\n"),
            "t.toml:8: camera.timeout_ms: 1000 ms is not longer than the frame period (2000 ms at "
            "frame_rate_hz = 0.5): every free-run frame would time out");
  EXPECT_THAT(Error(std::string(kMinimal) + "[modbus]\nidle_timeout_ms = 1\n"),
              StartsWith("t.toml:8: modbus.idle_timeout_ms: 1 is out of range (0 = no idle "
                         "timeout, or 1000..86400000"));
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_matched = 2.5\n"),
            "t.toml:8: recognition.min_matched: 2.5 is not a whole number (a count of matched "
            "edges, or -1 = from the model)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[modbus]\nmax_clients = 65\n"),
            "t.toml:8: modbus.max_clients: 65 is out of range (1..64)");
  EXPECT_EQ(Error(min + "[camera]\nuri = \"gige:GV01?reconnect_ms=1\"\n"),
            "t.toml:6: camera.uri: the URI option reconnect_ms is not for the cell: it reconnects "
            "by camera.reconnect_initial_ms and camera.reconnect_max_ms");
  // A slow frame rate in a triggered mode waits for the trigger, not the period; backend
  // "none" ignores the lines, as documented (they were checked against each other).
  CellConfig c;
  std::string error;
  EXPECT_TRUE(Parse(min + "[camera]\nuri = \"v4l2:/dev/video0\"\nframe_rate_hz = 0.5\n" +
                        "timeout_ms = 1000\n[trigger]\nmode = \"modbus\"\n",
                    &c, &error))
      << error;
  EXPECT_TRUE(
      Parse(std::string(kMinimal) +
                "[gpio]\nbackend = \"none\"\nready = { offset = 5 }\nbusy = { offset = 5 }\n",
            &c, &error))
      << error;
}

// A config in a directory reached through a symbolic link: "../x" means what the system makes
// of it (the link's target's parent), not the link's parent. The config's path is one line in
// messages even with a newline in it, and an empty path names --config.
TEST(CellConfig, PathsBesideALinkedConfigAndBadConfigPaths) {
  const std::string root = test::TempDir() + "/linked";
  std::filesystem::remove_all(root);
  std::filesystem::create_directories(root + "/real/cfg");
  std::filesystem::create_directories(root + "/elsewhere");
  std::filesystem::create_directory_symlink(root + "/real/cfg", root + "/elsewhere/cfg");
  std::ofstream(root + "/real/cfg/cell.toml") << "[camera]\nuri = \"v4l2:/dev/video0\"\n"
                                                 "[calibration]\nfile = \"../cam.yaml\"\n"
                                                 "[model]\nfiles = [\"../m.trbm\"]\n";
  CellConfig c;
  std::string error;
  ASSERT_TRUE(LoadCellConfig(root + "/elsewhere/cfg/cell.toml", &c, &error)) << error;
  EXPECT_EQ(c.calibration_file,
            std::filesystem::weakly_canonical(root + "/real").string() + "/cam.yaml");
  EXPECT_FALSE(LoadCellConfig("", &c, &error));
  EXPECT_EQ(error, "--config: an empty path (expected the TOML configuration file)");
  EXPECT_FALSE(LoadCellConfig(root + "/no\nsuch.toml", &c, &error));
  EXPECT_EQ(error.find('\n'), std::string::npos) << error;
  EXPECT_THAT(error, HasSubstr("no\\nsuch.toml:0: cannot open the configuration file: No such "
                               "file or directory"));
}

TEST(CellConfig, CameraUriTargets) {
  auto uri = [](const std::string& u) {
    CellConfig c;
    std::string error;
    const std::string text = "[camera]\nuri = \"" + u +
                             "\"\n[calibration]\nfile = \"c.yaml\"\n[model]\nfiles = [\"m\"]\n";
    EXPECT_TRUE(Parse(text, &c, &error)) << error;
    return c.camera.uri;
  };
  EXPECT_EQ(uri("images:frames/img%04d.pgm?rate=10"), "images:/cfg/frames/img%04d.pgm?rate=10");
  EXPECT_EQ(uri("images:dir"), "images:/cfg/dir");
  EXPECT_EQ(uri("replay:/data/run.trrec"), "replay:/data/run.trrec");
  EXPECT_EQ(uri("gige:Basler-12345?format=mono8"), "gige:Basler-12345?format=mono8");
  EXPECT_EQ(uri("v4l2:/dev/video2"), "v4l2:/dev/video2");
}

TEST(CellConfig, LoadResolvesAgainstTheFilesDirectory) {
  const auto dir = std::filesystem::path(test::TempDir()) / "cfgload";
  std::filesystem::create_directories(dir);
  const auto file = dir / "line1.toml";
  std::ofstream(file) << "[camera]\nuri = \"replay:run.trrec\"\n[calibration]\nfile = "
                         "\"cam.yaml\"\n[model]\nfiles = [\"cube.trbm\"]\n";
  CellConfig c;
  std::string error;
  ASSERT_TRUE(LoadCellConfig(file.string(), &c, &error)) << error;
  EXPECT_EQ(c.path, file.string());
  EXPECT_EQ(c.camera.uri, "replay:" + (dir / "run.trrec").string());
  EXPECT_EQ(c.calibration_file, (dir / "cam.yaml").string());
  EXPECT_EQ(c.model_files.at(0), (dir / "cube.trbm").string());
}

TEST(CellConfig, MissingFile) {
  CellConfig c;
  std::string error;
  EXPECT_FALSE(LoadCellConfig("/nonexistent/cell.toml", &c, &error));
  EXPECT_THAT(error, StartsWith("/nonexistent/cell.toml:0: "));
  // A FIFO (its open would wait for a writer: tribors-cell hung) and a directory.
  const std::string fifo = test::TempDir() + "/cell_fifo.toml";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_FALSE(LoadCellConfig(fifo, &c, &error));
  EXPECT_EQ(error, fifo + ":0: not a regular file (expected the TOML configuration)");
  EXPECT_FALSE(LoadCellConfig(test::TempDir(), &c, &error));
  EXPECT_EQ(error, test::TempDir() + ":0: not a regular file (expected the TOML configuration)");
}

TEST(CellConfig, UnknownKey) {
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nexposure = 5000\n"),
            "t.toml:3: camera.exposure: unknown key (expected one of: uri, exposure_us, gain_db, "
            "trigger, trigger_line, frame_rate_hz, buffer_count, timeout_ms, "
            "reconnect_initial_ms, reconnect_max_ms)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\ntrigger = { offset = 4, invert = true }\n"),
            "t.toml:8: gpio.trigger.invert: unknown key (expected one of: offset, name, "
            "active_low)");
}

TEST(CellConfig, UnknownTable) {
  EXPECT_EQ(Error(std::string(kMinimal) + "\n[recogniton]\ntime_budget_ms = 5\n"),
            "t.toml:8: recogniton: unknown table (expected one of: camera, calibration, model, "
            "recognition, trigger, modbus, gpio, cell, realtime, logging, recording, overlay)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[cell.camera_to_cel]\nt = [0, 0, 0]\n"),
            "t.toml:7: cell.camera_to_cel: unknown key (expected one of: camera_to_cell)");
}

TEST(CellConfig, WrongType) {
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\ntimeout_ms = \"1000\"\n"),
            "t.toml:3: camera.timeout_ms: expected an integer, got a string");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nbuffer_count = 4.0\n"),
            "t.toml:3: camera.buffer_count: expected an integer, got a floating-point number");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\ntime_budget_ms = \"25\"\n"),
            "t.toml:8: recognition.time_budget_ms: expected a number, got a string");
  EXPECT_EQ(Error(std::string(kMinimal) + "[realtime]\nlock_memory = 1\n"),
            "t.toml:8: realtime.lock_memory: expected a boolean, got an integer");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\nfile = \"c\"\n"
                  "[model]\nfiles = [\"a\", 3]\n"),
            "t.toml:6: model.files[1]: expected a string, got an integer");
  EXPECT_EQ(Error("camera = 3\n"), "t.toml:1: camera: expected a table, got an integer");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\nready = 5\n"),
            "t.toml:8: gpio.ready: expected an inline table { offset = N } or { name = \"LINE\" "
            "}, got an integer");
}

TEST(CellConfig, SearchRegion) {
  CellConfig c;
  std::string error;
  ASSERT_TRUE(
      Parse(std::string(kMinimal) + "[recognition]\nregion = [100, 80, 400, 300]\n", &c, &error))
      << error;
  EXPECT_EQ(c.recognition.region.x, 100);
  EXPECT_EQ(c.recognition.region.y, 80);
  EXPECT_EQ(c.recognition.region.width, 400);
  EXPECT_EQ(c.recognition.region.height, 300);
  ASSERT_TRUE(Parse(std::string(kMinimal) + "[recognition]\nregion = []\n", &c, &error)) << error;
  EXPECT_TRUE(c.recognition.region.whole_frame());
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nregion = [1, 2, 3]\n"),
            "t.toml:8: recognition.region: 3 entries, expected [x, y, width, height] in pixels or "
            "[] (whole frame)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nregion = [-1, 0, 100, 100]\n"),
            "t.toml:8: recognition.region[0]: -1 is out of range (0..65535)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nregion = [0, 0, 8, 100]\n"),
            "t.toml:8: recognition.region[2]: 8 is out of range (16..65535)");
  EXPECT_THAT(Error(std::string(kMinimal) + "[recognition]\nregion = [0, 0, 1.5, 100]\n"),
              StartsWith("t.toml:8: recognition.region[2]: expected an integer"));
}

TEST(CellConfig, OutOfRange) {
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\ntime_budget_ms = -3\n"),
            "t.toml:8: recognition.time_budget_ms: -3 is out of range (0..2000)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_matched_share = 1.5\n"),
            "t.toml:8: recognition.min_matched_share: 1.5 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_evidence = -0.1\n"),
            "t.toml:8: recognition.min_evidence: -0.1 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nfitted_edges_evidence = 2.5\n"),
            "t.toml:8: recognition.fitted_edges_evidence: 2.5 is out of range (0..2)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nfitted_edges_tight_evidence = -1\n"),
            "t.toml:8: recognition.fitted_edges_tight_evidence: -1 is out of range (0..2)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nfitted_edges_tight_residual_px = 11\n"),
            "t.toml:8: recognition.fitted_edges_tight_residual_px: 11 is out of range (0..10)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nconfident_evidence = 1.2\n"),
            "t.toml:8: recognition.confident_evidence: 1.2 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nconfident_matched_share = -1\n"),
            "t.toml:8: recognition.confident_matched_share: -1 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_matched_share_tight = 1.5\n"),
            "t.toml:8: recognition.min_matched_share_tight: 1.5 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nconfident_min_matched = -1\n"),
            "t.toml:8: recognition.confident_min_matched: -1 is out of range (0..1000)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\ndistance_margin = 1.5\n"),
            "t.toml:8: recognition.distance_margin: 1.5 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nstart_tilt_rings = 9\n"),
            "t.toml:8: recognition.start_tilt_rings: 9 is out of range (0..8)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nstall_hypotheses = -1\n"),
            "t.toml:8: recognition.stall_hypotheses: -1 is out of range (0..4096)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmax_continuation = 2\n"),
            "t.toml:8: recognition.max_continuation: 2 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_evidence_tight = 1.1\n"),
            "t.toml:8: recognition.min_evidence_tight: 1.1 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_evidence_tight_matched = 2\n"),
            "t.toml:8: recognition.min_evidence_tight_matched: 2 is out of range (3..1000)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_evidence_tight_matched = 5.5\n"),
            "t.toml:8: recognition.min_evidence_tight_matched: expected an integer, got a "
            "floating-point number");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_evidence_margin = 1.5\n"),
            "t.toml:8: recognition.min_evidence_margin: 1.5 is out of range (0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmin_explained = -0.5\n"),
            "t.toml:8: recognition.min_explained: -0.5 is out of range (-1 = from the model, or "
            "0..1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmax_segments = 50\n"),
            "t.toml:8: recognition.max_segments: 50 is less than recognition.search_segments "
            "(80)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nbuffer_count = 1\n"),
            "t.toml:3: camera.buffer_count: 1 is out of range (2..64)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nexposure_us = 0\n"),
            "t.toml:3: camera.exposure_us: 0 is out of range (-1 = leave the camera's setting, "
            "or 1..10000000)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nreconnect_initial_ms = 6000\n"),
            "t.toml:3: camera.reconnect_initial_ms: 6000 is more than camera.reconnect_max_ms "
            "(5000)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\nreconnect_initial_ms = 300\n"
                  "reconnect_max_ms = 100\n"),
            "t.toml:4: camera.reconnect_max_ms: 100 is less than camera.reconnect_initial_ms "
            "(300)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[realtime]\ncpu_affinity = [1, 1024]\n"),
            "t.toml:8: realtime.cpu_affinity[1]: 1024 is out of range (0..1023)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[realtime]\ncpu_affinity = [1, 2, 1]\n"),
            "t.toml:8: realtime.cpu_affinity[2]: 1 is listed twice");
  EXPECT_EQ(Error(std::string(kMinimal) + "[realtime]\nsched_fifo_priority = 100\n"),
            "t.toml:8: realtime.sched_fifo_priority: 100 is out of range (0..99)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[overlay]\nevery = 0\n"),
            "t.toml:8: overlay.every: 0 is out of range (1..1000000)");
  EXPECT_EQ(Error(std::string(kMinimal) + "job = 1\n"),
            "t.toml:7: model.job: 1 is out of range (0..0)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\nfile = \"c\"\n"
                  "[model]\nfiles = []\n"),
            "t.toml:6: model.files: 0 entries, expected 1..16");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recognition]\nmax_residual_px = nan\n"),
            "t.toml:8: recognition.max_residual_px: nan is out of range (-1 = from the model, or "
            "0.1..100)");
}

TEST(CellConfig, BadEnum) {
  EXPECT_EQ(Error(std::string(kMinimal) + "[trigger]\nmode = \"freerun\"\n"),
            "t.toml:8: trigger.mode: \"freerun\" is not one of free_run, modbus, gpio, camera");
  EXPECT_EQ(Error(std::string(kMinimal) + "[modbus]\nword_order = \"big\"\n"),
            "t.toml:8: modbus.word_order: \"big\" is not one of high_first, low_first");
  EXPECT_EQ(Error(std::string(kMinimal) + "[logging]\nlevel = \"verbose\"\n"),
            "t.toml:8: logging.level: \"verbose\" is not one of error, warn, info, debug");
  EXPECT_EQ(Error(std::string(kMinimal) + "[recording]\nselect = \"reject\"\n"),
            "t.toml:8: recording.select: \"reject\" is not one of all, rejects");
  EXPECT_EQ(Error(std::string(kMinimal) + "[overlay]\nselect = \"matches\"\n"),
            "t.toml:8: overlay.select: \"matches\" is not one of all, rejects");
}

TEST(CellConfig, MissingRequired) {
  EXPECT_EQ(Error("[calibration]\nfile = \"c\"\n[model]\nfiles = [\"a\"]\n"),
            "t.toml:0: camera.uri: required key missing");
  EXPECT_EQ(Error("[camera]\nexposure_us = 100\n"), "t.toml:1: camera.uri: required key missing");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\n"),
            "t.toml:3: calibration.file: required key missing");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\nfile = \"c\"\n"),
            "t.toml:0: model.files: required key missing");
  EXPECT_EQ(Error("[camera]\nuri = \"\"\n"), "t.toml:2: camera.uri: must not be empty");
}

TEST(CellConfig, BadCameraUri) {
  const std::string e = Error("[camera]\nuri = \"replay:run.trrec?pase=fast\"\n");
  EXPECT_THAT(e, StartsWith("t.toml:2: camera.uri: "));
  EXPECT_THAT(e, HasSubstr("pase"));
  EXPECT_THAT(Error("[camera]\nuri = \"usb:0\"\n"), StartsWith("t.toml:2: camera.uri: "));
}

// A "\n" or "\u0000" in a string value: refused at its line, shown escaped (one line). A NUL
// in a path would otherwise open a file other than the one the config names.
TEST(CellConfig, ControlCharactersInStringsAreRefused) {
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\\n\"\n"),
            "t.toml:2: camera.uri: \"v4l2:/dev/video0\\n\": control character \"\\n\" at byte 16 "
            "(expected printable text)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\nfile = \"c\\tam.yaml\"\n"
                  "[model]\nfiles = [\"a.trbm\"]\n"),
            "t.toml:4: calibration.file: \"c\\tam.yaml\": control character \"\\t\" at byte 1 "
            "(expected printable text)");
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\nfile = \"cam.yaml\"\n"
                  "[model]\nfiles = [\"a.trbm\", \"b\\u0000.trbm\"]\n"),
            "t.toml:6: model.files[1]: \"b\\x00.trbm\": control character \"\\x00\" at byte 1 "
            "(expected printable text)");
  // In a quoted key or table name too: the message shows it escaped.
  EXPECT_EQ(Error(std::string(kMinimal) + "[camera.\"a\\nb\"]\n"),
            "t.toml:7: camera.a\\nb: unknown key (expected one of: uri, exposure_us, gain_db, "
            "trigger, trigger_line, frame_rate_hz, buffer_count, timeout_ms, reconnect_initial_ms, "
            "reconnect_max_ms)");
  EXPECT_THAT(Error("[\"t\\u0000x\"]\nk = 1\n"), StartsWith("t.toml:1: t\\x00x: unknown table"));
  // Text beyond ASCII is not a control character.
  CellConfig config;
  std::string error;
  std::string text = kMinimal;
  text.replace(text.find("a.trbm"), 6, "Prüfteil.trbm");
  EXPECT_TRUE(Parse(text, &config, &error)) << error;
}

TEST(CellConfig, CameraTriggerMustAgreeWithTriggerMode) {
  EXPECT_EQ(Error("[camera]\nuri = \"v4l2:/dev/video0\"\ntrigger = \"hardware\"\n"
                  "[calibration]\nfile = \"c\"\n[model]\nfiles = [\"a\"]\n"
                  "[trigger]\nmode = \"modbus\"\n"),
            "t.toml:3: camera.trigger: \"hardware\" contradicts trigger.mode = \"modbus\" (which "
            "needs \"software\")");
  CellConfig c;
  std::string error;
  EXPECT_TRUE(
      Parse("[camera]\nuri = \"v4l2:/dev/video0\"\ntrigger = \"hardware\"\n"
            "[calibration]\nfile = \"c\"\n[model]\nfiles = [\"a\"]\n"
            "[trigger]\nmode = \"camera\"\n",
            &c, &error))
      << error;
}

TEST(CellConfig, TriggerModeNeedsItsInterface) {
  EXPECT_EQ(
      Error(std::string(kMinimal) + "[trigger]\nmode = \"modbus\"\n[modbus]\nenabled = false\n"),
      "t.toml:8: trigger.mode: \"modbus\" needs modbus.enabled = true");
  EXPECT_EQ(Error(std::string(kMinimal) + "[trigger]\nmode = \"gpio\"\n"),
            "t.toml:8: trigger.mode: \"gpio\" needs gpio.backend = \"gpiod\"");
  EXPECT_EQ(
      Error(std::string(kMinimal) + "[trigger]\nmode = \"gpio\"\n[gpio]\nbackend = \"gpiod\"\n"),
      "t.toml:9: gpio.trigger: required when trigger.mode = \"gpio\"");
}

TEST(CellConfig, GpioLines) {
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\ntrigger = { offset = 4, name = \"IN\" }\n"),
            "t.toml:8: gpio.trigger: give offset or name, not both");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\nbusy = { active_low = true }\n"),
            "t.toml:8: gpio.busy: expected offset = N or name = \"LINE\"");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\npass = { offset = -1 }\n"),
            "t.toml:8: gpio.pass.offset: -1 is out of range (0..1023)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\ntrigger_edge = \"up\"\n"),
            "t.toml:8: gpio.trigger_edge: \"up\" is not one of rising, falling, both");
  EXPECT_EQ(Error(std::string(kMinimal) + "[gpio]\ndebounce_us = 2000000\n"),
            "t.toml:8: gpio.debounce_us: 2000000 is out of range (0..1000000)");
}

TEST(CellConfig, Rotation) {
  EXPECT_EQ(Error(std::string(kMinimal) +
                  "[cell]\ncamera_to_cell = { R = [1, 0.3, 0, 0, 1, 0, 0, 0, 1] }\n"),
            "t.toml:8: cell.camera_to_cell.R: not a rotation (R*R^T differs from I by 0.3)");
  EXPECT_EQ(
      Error(std::string(kMinimal) + "[cell.camera_to_cell]\nR = [1, 0, 0, 0, 1, 0, 0, 0, -1]\n"),
      "t.toml:8: cell.camera_to_cell.R: not a rotation (determinant -1, expected +1)");
  EXPECT_EQ(Error(std::string(kMinimal) + "[cell.camera_to_cell]\nR = [1, 0, 0, 0, 1, 0, 0, 0]\n"),
            "t.toml:8: cell.camera_to_cell.R: expected 9 numbers, got 8");
  EXPECT_EQ(Error(std::string(kMinimal) + "[cell.camera_to_cell]\nt = [0, \"1\", 0]\n"),
            "t.toml:8: cell.camera_to_cell.t[1]: expected a number, got a string");
  EXPECT_EQ(Error(std::string(kMinimal) + "[cell.camera_to_cell]\nt = [0, 0]\n"),
            "t.toml:8: cell.camera_to_cell.t: expected 3 numbers, got 2");
}

TEST(CellConfig, RotationFromRollPitchYaw) {
  CellConfig c;
  std::string error;
  ASSERT_TRUE(
      Parse(std::string(kMinimal) + "[cell.camera_to_cell]\nrpy_deg = [0, 0, 90]\nt = [1, 2, 3]\n",
            &c, &error))
      << error;
  const std::array<double, 9> rz90 = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(c.camera_to_cell_R[i], rz90[i], 1e-12) << i;
  EXPECT_EQ(c.camera_to_cell_t, (std::array<double, 3>{1, 2, 3}));

  // R = Rz * Ry * Rx: x = 90, then y = 90 maps the camera's x axis to -z.
  ASSERT_TRUE(
      Parse(std::string(kMinimal) + "[cell.camera_to_cell]\nrpy_deg = [90, 90, 0]\n", &c, &error))
      << error;
  const std::array<double, 9> ry90rx90 = {0, 1, 0, 0, 0, -1, -1, 0, 0};
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(c.camera_to_cell_R[i], ry90rx90[i], 1e-12) << i;
}

TEST(CellConfig, RotationAndRpyTogether) {
  EXPECT_EQ(Error(std::string(kMinimal) +
                  "[cell.camera_to_cell]\nR = [1, 0, 0, 0, 1, 0, 0, 0, 1]\nrpy_deg = [0, 0, 0]\n"),
            "t.toml:9: cell.camera_to_cell.rpy_deg: give R or rpy_deg, not both");
}

TEST(CellConfig, DriverOptionsValidatedByTheDrivers) {
  // After "file:line: " comes ModbusServerOptions::IsValid's / GpioOptions::IsValid's own
  // message, which names the key; the line is that key's (else the table's).
  const std::string e = Error(std::string(kMinimal) +
                              "\n[modbus]\nlisten_address = \"0.0.0.0\"\n"
                              "allowed_clients = [\"10.0.0.1\",\n  \"10.0.0.300\"]\n");
  EXPECT_THAT(e, StartsWith("t.toml:11: modbus.allowed_clients[1]"));
  EXPECT_THAT(e, HasSubstr("10.0.0.300"));
  EXPECT_THAT(Error(std::string(kMinimal) + "[modbus]\nlisten_address = \"localhost\"\n"),
              StartsWith("t.toml:8: modbus.listen_address"));
  EXPECT_THAT(Error(std::string(kMinimal) + "[modbus]\nmax_clients = 1000\n"),
              StartsWith("t.toml:8: modbus.max_clients"));
  EXPECT_THAT(
      Error(std::string(kMinimal) +
            "[trigger]\nmode = \"gpio\"\n[gpio]\nbackend = \"gpiod\"\ntrigger = { offset = 3 }\n"
            "fault = { offset = 3 }\n"),
      StartsWith("t.toml:12: gpio.fault"));

  // Not validated when the server is off.
  CellConfig c;
  std::string error;
  EXPECT_TRUE(Parse(std::string(kMinimal) +
                        "[trigger]\noverwrite_unacknowledged = true\n[modbus]\nenabled = " +
                        "false\nallowed_clients = [\"10.0.0.300\"]\n",
                    &c, &error))
      << error;
}

// Without Modbus nothing can acknowledge a result: waiting for RESULT ACK (the default) would
// stop the cell after its first result, in every trigger mode, so the config is refused.
TEST(CellConfig, WaitingForAnAckNeedsModbus) {
  EXPECT_EQ(Error(std::string(kMinimal) + "[modbus]\nenabled = false\n"),
            "t.toml:8: modbus.enabled: false needs trigger.overwrite_unacknowledged = true (its "
            "default, false, waits for the PLC's RESULT ACK, which only Modbus carries)");
  EXPECT_EQ(Error(std::string(kMinimal) +
                  "[trigger]\noverwrite_unacknowledged = false\n[modbus]\nenabled = false\n"),
            "t.toml:8: trigger.overwrite_unacknowledged: false needs modbus.enabled = true (only "
            "the PLC's RESULT ACK clears a result; without Modbus set it to true)");
  EXPECT_EQ(Error(std::string(kMinimal) +
                  "[trigger]\nmode = \"free_run\"\noverwrite_unacknowledged = false\n[modbus]\n"
                  "enabled = false\n"),
            "t.toml:9: trigger.overwrite_unacknowledged: false needs modbus.enabled = true (only "
            "the PLC's RESULT ACK clears a result; without Modbus set it to true)");
  CellConfig c;
  std::string error;
  EXPECT_TRUE(Parse(std::string(kMinimal) +
                        "[trigger]\noverwrite_unacknowledged = true\n[modbus]\nenabled = false\n",
                    &c, &error))
      << error;
}

TEST(CellConfig, TomlSyntaxError) {
  const std::string e = Error(std::string(kMinimal) + "[recognition]\ntime_budget_ms = \n");
  EXPECT_THAT(e, StartsWith("t.toml:8: "));
  EXPECT_GT(e.size(), std::string("t.toml:8: ").size());
  // A key given twice is a TOML error too.
  EXPECT_THAT(Error(std::string(kMinimal) + "[overlay]\nevery = 1\nevery = 2\n"),
              StartsWith("t.toml:9: "));
}

TEST(CellConfig, FailureLeavesTheConfigUntouched) {
  CellConfig c;
  c.camera.uri = "untouched";
  std::string error;
  EXPECT_FALSE(Parse(std::string(kMinimal) + "[overlay]\nevery = 0\n", &c, &error));
  EXPECT_EQ(c.camera.uri, "untouched");
}

}  // namespace
}  // namespace tribors::cell
