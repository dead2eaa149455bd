// `tribors recording info FILE` and `tribors recording export FILE -o DIR`.
#include <CLI/CLI.hpp>

#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <string>

#include "core/util/printable.hpp"
#include "drivers/camera/pgm.hpp"
#include "drivers/camera/recording.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::tools {
namespace {

using camera::FrameStatus;
using camera::RecordingReader;

void OpenOrThrow(RecordingReader& reader, const std::string& path) {
  if (reader.open(path) != 0) throw InputError(reader.reason());
}

void RunInfo(const std::string& path) {
  RecordingReader reader;
  OpenOrThrow(reader, path);
  const auto& h = reader.header();
  std::printf("file:        %s\n", path.c_str());
  std::printf("format:      trrec v%u, %dx%d %s, %u bytes per frame\n", h.version, reader.width(),
              reader.height(), camera::PixelFormatName(reader.format()), h.frame_bytes);
  // The text fields come from the file: control characters escaped (one line each).
  std::printf("source:      %s\n",
              h.source_uri[0] ? EscapeControl(h.source_uri).c_str() : "(unknown)");
  std::printf("camera:      %s%s%s\n",
              h.camera_model[0] ? EscapeControl(h.camera_model).c_str() : "(unknown)",
              h.camera_serial[0] ? ", serial " : "", EscapeControl(h.camera_serial).c_str());
  if (h.created_unix_ns > 0) {
    const std::time_t t = static_cast<std::time_t>(h.created_unix_ns / 1000000000LL);
    char when[64];
    std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
    std::printf("created:     %s\n", when);
  }
  char exposure[32] = "?", gain[32] = "?";
  if (h.exposure_us >= 0) std::snprintf(exposure, sizeof exposure, "%g", h.exposure_us);
  if (h.gain_db >= 0) std::snprintf(gain, sizeof gain, "%g", h.gain_db);
  std::printf("settings:    exposure %s us, gain %s dB, nominal %.3f Hz\n", exposure, gain,
              h.frame_rate_hz);
  std::uint64_t good = 0;
  std::int64_t first_ts = 0, last_ts = 0;
  // Timestamps that do not go forward and frame ids that repeat or go back (a camera reset, a
  // recording spliced from two, a crafted file): the replay treats them as clock jumps, and a
  // duration over them means nothing.
  std::uint64_t not_later = 0, ids_back = 0, first_not_later = 0, first_id_back = 0;
  std::uint64_t previous_id = 0;
  std::string bad;
  std::uint64_t bad_count = 0;
  for (std::uint64_t i = 0; i < reader.frame_count(); ++i) {
    const auto f = reader.frame(i);
    if (f.status == FrameStatus::kOk) {
      if (good > 0 && f.timestamp_ns <= last_ts && not_later++ == 0) first_not_later = i;
      if (good > 0 && f.frame_id <= previous_id && ids_back++ == 0) first_id_back = i;
      if (good == 0) first_ts = f.timestamp_ns;
      last_ts = f.timestamp_ns;
      previous_id = f.frame_id;
      ++good;
    } else {
      ++bad_count;
      bad += "  frame " + std::to_string(i) + ": " + camera::FrameStatusName(f.status) + "\n";
    }
  }
  std::printf(
      "frames:      %" PRIu64 " (header count %" PRIu64 ", %" PRIu64 " complete records%s)\n",
      reader.frame_count(), static_cast<std::uint64_t>(h.frame_count), reader.complete_records(),
      reader.count_stale() ? "; count stale: writer was interrupted" : "");
  std::printf("good:        %" PRIu64 "\n", good);
  if (good > 1 && not_later == 0) {
    // In double: two timestamps far apart (a crafted or a camera-reset clock) overflow int64.
    const double seconds = (static_cast<double>(last_ts) - static_cast<double>(first_ts)) * 1e-9;
    std::printf("duration:    %.3f s, %.2f fps\n", seconds,
                static_cast<double>(good - 1) / seconds);
  }
  if (not_later > 0)
    std::printf("clock:       %" PRIu64
                " timestamp(s) not after the frame before, the first at frame %" PRIu64
                " (no duration)\n",
                not_later, first_not_later);
  if (ids_back > 0)
    std::printf("frame ids:   %" PRIu64 " repeated or going back, the first at frame %" PRIu64 "\n",
                ids_back, first_id_back);
  std::printf("bad:         %" PRIu64 "\n%s", bad_count, bad.c_str());
  if (bad_count > 0) SetExitCode(kExitFailure);
}

void RunExport(const std::string& path, const std::string& dir, long first, long count) {
  RecordingReader reader;
  OpenOrThrow(reader, path);
  // The arguments first: a refused export leaves no directory behind.
  if (first < 0) throw InputError(Where("--first", 0, "expected a frame index >= 0"));
  if (static_cast<std::uint64_t>(first) >= reader.frame_count())
    throw InputError(Where("--first", 0,
                           "frame " + std::to_string(first) + ": expected an index below the " +
                               std::to_string(reader.frame_count()) + " frames of " + path));
  if (count == 0 || count < -1)
    throw InputError(Where("--count", 0, std::to_string(count) + ": expected a frame count >= 1"));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError(Where(dir, 0, "cannot create directory: " + ec.message()));
  // first < frame_count(): the frames left cannot overflow, first + count could.
  const std::uint64_t left = reader.frame_count() - static_cast<std::uint64_t>(first);
  const std::uint64_t end =
      static_cast<std::uint64_t>(first) +
      (count < 0 ? left : std::min<std::uint64_t>(left, static_cast<std::uint64_t>(count)));
  const int bpp = camera::BytesPerPixel(reader.format());
  std::uint64_t written = 0, bad = 0;
  for (std::uint64_t i = static_cast<std::uint64_t>(first); i < end; ++i) {
    const auto f = reader.frame(i);
    if (f.status != FrameStatus::kOk) {
      std::fprintf(stderr, "recording export: %s: frame %" PRIu64 ": %s (skipped)\n", path.c_str(),
                   i, camera::FrameStatusName(f.status));
      ++bad;
      continue;
    }
    char name[64];
    std::snprintf(name, sizeof(name), "/frame%06" PRIu64 ".pgm", i);
    const std::string out = dir + name;
    // A FIFO of that name would block the open until a reader comes.
    if (const std::string why = NotARegularFile(out); !why.empty())
      throw InputError(Where(out, 0, why));
    if (camera::WritePgm(out.c_str(), f.pixels, reader.width(), reader.height(),
                         static_cast<std::ptrdiff_t>(reader.width()) * bpp, bpp) != 0)
      throw InputError(Where(out, 0, "cannot write"));
    ++written;
  }
  std::printf("exported %" PRIu64 " frames to %s%s\n", written, dir.c_str(),
              bad ? (" (" + std::to_string(bad) + " bad frames skipped)").c_str() : "");
  if (bad > 0) SetExitCode(kExitFailure);
}

}  // namespace

void AddRecordingCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("recording", "Inspect and export .trrec recordings");
  cmd->require_subcommand(1);

  auto info_file = std::make_shared<std::string>();
  CLI::App* info = cmd->add_subcommand(
      "info", "Summarize a recording: geometry, camera, frames, bad frames (exit 1 if any)");
  info->add_option("FILE", *info_file, "Recording (.trrec)")->required();
  info->callback([info_file] { RunInfo(*info_file); });

  struct ExportOptions {
    std::string file, dir;
    long first = 0, count = -1;
  };
  auto e = std::make_shared<ExportOptions>();
  CLI::App* exp = cmd->add_subcommand("export", "Write each good frame as DIR/frameNNNNNN.pgm");
  exp->add_option("FILE", e->file, "Recording (.trrec)")->required();
  exp->add_option("-o,--output", e->dir, "Output directory (created)")->required();
  exp->add_option("--first", e->first, "First frame index");
  exp->add_option("--count", e->count, "Number of frames (default: all)");
  exp->callback([e] { RunExport(e->file, e->dir, e->first, e->count); });
}

}  // namespace tribors::tools
