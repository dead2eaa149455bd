#pragma once
/// The cell configuration (TOML, toml++): everything tribors-cell needs, validated at load.
/// Unknown keys and bad values are errors `file:line: key: what was expected`; nothing is
/// silently ignored or defaulted from a typo. Relative paths (calibration, models, recordings,
/// overlay dir, and the path of `replay:`/`images:` camera URIs) resolve against the directory of
/// the config file, so /etc/tribors/line1.toml can say `files = ["cube.trbm"]`.
///
/// Layout (every key optional unless marked required; see config/*.toml for commented examples):
///
///   [camera]        uri (required), exposure_us, gain_db, trigger = "free_run"|"software"|
///                   "hardware", trigger_line, frame_rate_hz, buffer_count, timeout_ms,
///                   reconnect_initial_ms, reconnect_max_ms
///   [calibration]   file (required): OpenCV YAML
///   [model]         files (required, 1..16): list of .trbm paths, job i = files[i]; job: start job
///   [recognition]   time_budget_ms, search_segments, max_hypotheses, stall_hypotheses,
///                   batch_triplets, matches_per_triplet, max_segments, min_matched, min_explained,
///                   max_residual_px, min_matched_share, min_matched_share_tight,
///                   fitted_edges_evidence, fitted_edges_tight_evidence,
///                   fitted_edges_tight_residual_px, confident_score, confident_evidence,
///                   confident_matched_share, confident_min_matched, distance_margin,
///                   min_evidence, min_evidence_tight, min_evidence_tight_matched,
///                   max_continuation, min_evidence_margin, start_tilt_rings,
///                   region = [x, y, width, height]
///   [trigger]       mode = "free_run"|"modbus"|"gpio"|"camera"; overwrite_unacknowledged (bool)
///   [modbus]        enabled, listen_address, port, max_clients, allowed_clients (list),
///                   word_order = "high_first"|"low_first", unit_id, idle_timeout_ms
///   [gpio]          backend = "none"|"gpiod", chip, consumer, trigger = { offset|name,
///                   active_low }, trigger_edge = "rising"|"falling"|"both", debounce_us,
///                   pulse_ms, ready/busy/pass/reject/fault = { offset|name, active_low }
///   [cell]          camera_to_cell: { R = [9 numbers, row-major, orthonormal], t = [3, metres] }
///                   (x_cell = R x_cam + t); default identity
///   [realtime]      cpu_affinity = [cpu ids], sched_fifo_priority (0 = off, 1..99),
///                   lock_memory (bool)
///   [logging]       level = "error"|"warn"|"info"|"debug", results = bool (one line per result)
///   [recording]     frames = path of a .trrec to write (empty = off), features = path of a
///                   feature log of the matches (empty = off; one per job with several models),
///                   max_frames, select = "all"|"rejects"
///   [overlay]       dir = directory for overlay images (empty = off), every = N (1 = every
///                   selected result), select = "all"|"rejects"
///
/// Ranges checked at load (integers must be TOML integers; numbers may be either):
///   camera: exposure_us 1..1e7 or -1 (leave), gain_db 0..60 or -1 (leave), trigger_line 0..15,
///     frame_rate_hz 0..1000, buffer_count 2..64, timeout_ms 1..60000, reconnect_initial_ms and
///     reconnect_max_ms 10..60000 with initial <= max; uri must pass camera::CreateFrameSource
///     (syntax and options; nothing is opened). camera.trigger is optional and, when given, must
///     agree with trigger.mode (free_run -> "free_run", modbus/gpio -> "software", camera ->
///     "hardware"); the camera's trigger mode is always derived from trigger.mode.
///   model: files 1..16 non-empty entries, job 0..files-1.
///   recognition: time_budget_ms 0..2000, search_segments 3..512 (<= max_segments),
///     max_hypotheses 1..4096, stall_hypotheses 0..4096 (0 = off), batch_triplets 1..64,
///     matches_per_triplet 1..16, max_segments 16..65535, min_matched 1..1000, min_explained 0..1,
///     max_residual_px 0.1..100 (these three: or -1 = from the model), min_matched_share,
///     min_matched_share_tight, confident_score, confident_evidence, confident_matched_share,
///     min_evidence, max_continuation, min_evidence_margin 0..1, fitted_edges_evidence and
///     fitted_edges_tight_evidence 0..2 (above 1: off), fitted_edges_tight_residual_px 0..10,
///     min_evidence_tight 0..1 (at or above min_evidence: off), min_evidence_tight_matched 3..1000,
///     confident_min_matched 0..1000, distance_margin 0..1, start_tilt_rings 0..8,
///     region [] or 4 integers (x, y >= 0,
///     width, height >= 16; inside the calibration's frame, checked at start).
///   trigger: mode "modbus" needs modbus.enabled; "gpio" needs gpio.backend = "gpiod" and
///     gpio.trigger, and a gpio.trigger needs mode "gpio" (it is read in no other mode).
///   camera: timeout_ms longer than exposure_us, and in free run than the frame period.
///   modbus: port 0..65535, max_clients 1..64, allowed_clients 0..256 strings, unit_id 0..255,
///     idle_timeout_ms 0 or 1000..86400000; then io::ModbusServerOptions::IsValid (job_count =
///     number of model files), skipped when enabled = false.
///   recording: frames and the features logs (one per job, FeatureLogPath) are none of the
///     files the cell reads (the replay recording or the images: camera's files, the models,
///     the calibration, this file), also through links.
///   gpio: lines { offset = 0..1023 | name = "X", active_low = bool } (exactly one of offset and
///     name), debounce_us 0..1000000, pulse_ms 1..10000; then io::GpioOptions::IsValid.
///     backend = "none" ignores the lines (GPIO off).
///   cell.camera_to_cell: R 9 numbers with |R*R^T - I| <= 1e-6 and det +1, or instead
///     rpy_deg = [rx, ry, rz] (degrees, -360..360; R = Rz*Ry*Rx; R and rpy_deg together is an
///     error); t 3 numbers in -100..100 m.
///   realtime: cpu_affinity ids 0..1023 (no duplicates), sched_fifo_priority 0..99.
///   recording: max_frames 0..2^31-1. overlay: every 1..1000000.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/recognizer.hpp"
#include "drivers/io/gpio.hpp"
#include "drivers/io/modbus_server.hpp"

namespace tribors::cell {

enum class TriggerSource : std::uint8_t {
  kFreeRun,  ///< recognize every frame the camera delivers
  kModbus,   ///< one cycle per trigger-bit edge from the PLC (software trigger of the camera)
  kGpio,     ///< one cycle per debounced GPIO input edge (software trigger of the camera)
  kCamera,   ///< the camera's hardware trigger; every frame it delivers is one cycle
};
const char* ToString(TriggerSource source);

/// Which results `[recording]` and `[overlay]` keep.
enum class SaveSelect : std::uint8_t {
  kAll,      ///< every recognized frame
  kRejects,  ///< only frames whose result is a reject (what to look at, or retrain on)
};

struct CameraSettings {
  std::string uri;           ///< FrameSource URI (replay:, images:, v4l2:, gige:)
  double exposure_us = -1;   ///< < 0: leave the camera's setting
  double gain_db = -1;       ///< < 0: leave the camera's setting
  double frame_rate_hz = 0;  ///< 0: the camera's default
  int trigger_line = 0;      ///< for TriggerSource::kCamera
  int buffer_count = 4;      ///< 2..64
  int timeout_ms = 1000;     ///< grab timeout -> camera_timeout fault, 1..60000
  int reconnect_initial_ms = 200;
  int reconnect_max_ms = 5000;
};

struct RecognitionSettings {
  double time_budget_ms = RecognizerLimits{}.time_budget_ms;  ///< 0 = unlimited
  int search_segments = RecognizerLimits{}.search_segments;
  int max_hypotheses = RecognizerLimits{}.max_hypotheses;
  int stall_hypotheses = RecognizerLimits{}.stall_hypotheses;  ///< 0 = off
  int batch_triplets = RecognizerLimits{}.batch_triplets;
  int matches_per_triplet = RecognizerLimits{}.matches_per_triplet;
  int max_segments = RecognizerLimits{}.max_segments;
  double min_matched = -1;  ///< negative: from the model's training statistics
  double min_explained = -1;
  double max_residual_px = -1;
  double min_matched_share = RecognizerOptions{}.min_matched_share;
  double min_matched_share_tight = RecognizerOptions{}.min_matched_share_tight;
  double fitted_edges_evidence = RecognizerOptions{}.fitted_edges_evidence;
  double fitted_edges_tight_evidence = RecognizerOptions{}.fitted_edges_tight_evidence;
  double fitted_edges_tight_residual_px = RecognizerOptions{}.fitted_edges_tight_residual_px;
  double confident_score = RecognizerOptions{}.confident_score;
  double confident_evidence = RecognizerOptions{}.confident_evidence;
  double confident_matched_share = RecognizerOptions{}.confident_matched_share;
  int confident_min_matched = RecognizerOptions{}.confident_min_matched;
  double distance_margin = RecognizerOptions{}.distance_margin;
  double min_evidence = RecognizerOptions{}.min_evidence;
  double min_evidence_tight = RecognizerOptions{}.min_evidence_tight;
  int min_evidence_tight_matched = RecognizerOptions{}.min_evidence_tight_matched;
  double max_continuation = RecognizerOptions{}.max_continuation;
  double min_evidence_margin = RecognizerOptions{}.min_evidence_margin;
  int start_tilt_rings = RecognizerOptions{}.start_tilt_rings;
  SearchRegion region;  ///< [px]; whole frame by default
};

struct RealtimeSettings {
  std::vector<int> cpu_affinity;  ///< empty = no pinning
  int sched_fifo_priority = 0;    ///< 0 = normal scheduling, 1..99 = SCHED_FIFO
  bool lock_memory = true;        ///< mlockall where permitted (a warning otherwise)
};

struct CellConfig {
  std::string path;  ///< the file it came from (for messages)
  CameraSettings camera;
  std::string calibration_file;
  std::vector<std::string> model_files;  ///< job i -> model_files[i]
  int start_job = 0;
  RecognitionSettings recognition;
  TriggerSource trigger = TriggerSource::kFreeRun;
  bool overwrite_unacknowledged = false;  ///< free-running overwrite of unacked results
  bool modbus_enabled = true;
  io::ModbusServerOptions modbus;  ///< job_count is set from model_files
  io::GpioOptions gpio;
  std::array<double, 9> camera_to_cell_R = {1, 0, 0, 0, 1, 0, 0, 0, 1};  ///< row-major
  std::array<double, 3> camera_to_cell_t = {0, 0, 0};                    ///< [m]
  RealtimeSettings realtime;
  std::string log_level = "info";
  bool log_results = true;
  std::string record_frames;    ///< .trrec path; empty = off
  std::string record_features;  ///< feature log path; empty = off
  int record_max_frames = 0;    ///< 0 = unlimited (counts the frames written)
  SaveSelect record_select = SaveSelect::kAll;
  std::string overlay_dir;  ///< empty = off
  int overlay_every = 1;    ///< every N-th of the selected results
  SaveSelect overlay_select = SaveSelect::kAll;
};

/// [recording] features: the log of job `job` of `jobs`: the path itself for one model, else
/// "<stem>.job<N><ext>" (a log belongs to one model).
std::string FeatureLogPath(const std::string& path, std::size_t job, std::size_t jobs);

/// Parses and validates `path`. On failure returns false and sets `error` to one line
/// `file:line: key: what was expected` (line 0 when the problem is the whole file).
bool LoadCellConfig(const std::string& path, CellConfig* config, std::string* error);
/// Same, from text (`name` is used in messages). Relative paths resolve against `base_dir`.
bool ParseCellConfig(const std::string& text, const std::string& name, const std::string& base_dir,
                     CellConfig* config, std::string* error);

}  // namespace tribors::cell
