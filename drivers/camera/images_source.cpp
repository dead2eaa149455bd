#include "drivers/camera/images_source.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

#include "drivers/camera/clock.hpp"
#include "drivers/camera/convert.hpp"
#include "drivers/camera/pgm.hpp"

namespace tribors::camera {
namespace {

constexpr std::size_t kMaxHeaderBytes = 4096;  // room for comments in a PGM header
constexpr int kMaxIndexProbe = 100000000;

bool FileExists(const char* path) {
  struct stat st {};
  return ::stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

bool HasPgmExtension(const std::string& name) {
  if (name.size() < 4) return false;
  std::string ext = name.substr(name.size() - 4);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".pgm";
}

}  // namespace

bool IsIndexPattern(const std::string& pattern) {
  int conversions = 0;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < pattern.size() && (pattern[j] == '0' || pattern[j] == '-'))
      ++j;
    while (j < pattern.size() && pattern[j] >= '0' && pattern[j] <= '9')
      ++j;
    if (j >= pattern.size() || (pattern[j] != 'd' && pattern[j] != 'i' && pattern[j] != 'u'))
      return false;
    ++conversions;
    i = j;
  }
  return conversions == 1;
}

ImagesSource::ImagesSource(std::string target, ImagesOptions options, std::string uri)
    : target_(std::move(target)), options_(options) {
  info_.kind = "images";
  info_.uri = uri.empty() ? "images:" + target_ : std::move(uri);
  info_.finite = !options_.loop;
  path_buffer_[0] = '\0';
}

ImagesSource::~ImagesSource() {
  close();
}

const char* ImagesSource::PathOf(std::size_t i) {
  if (!pattern_) return files_[i].c_str();
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
  std::snprintf(path_buffer_, sizeof(path_buffer_), target_.c_str(),
                first_index_ + static_cast<int>(i));
#pragma GCC diagnostic pop
  return path_buffer_;
}

int ImagesSource::open() {
  if (state_ != SourceState::kClosed) close();
  files_.clear();
  count_ = 0;
  pattern_ = false;
  std::error_code ec;
  if (target_.find('%') != std::string::npos) {
    if (!IsIndexPattern(target_))
      return Fail(-EINVAL,
                  "images:%s: a pattern needs exactly one integer conversion such as %%04d",
                  target_.c_str());
    if (target_.size() >= sizeof(path_buffer_) - 16)
      return Fail(-ENAMETOOLONG, "images:%s: pattern too long", target_.c_str());
    pattern_ = true;
    if (options_.start_index >= 0) {
      first_index_ = options_.start_index;
    } else {
      first_index_ = 0;
      if (!FileExists(PathOf(0))) first_index_ = 1;
    }
    while (count_ < static_cast<std::size_t>(kMaxIndexProbe) && FileExists(PathOf(count_)))
      ++count_;
    if (count_ == 0) {
      first_index_ = options_.start_index >= 0 ? options_.start_index : 0;
      return Fail(-ENOENT, "images:%s: no file for index %d (%s)", target_.c_str(), first_index_,
                  PathOf(0));
    }
  } else if (std::filesystem::is_directory(target_, ec)) {
    for (const auto& entry : std::filesystem::directory_iterator(target_, ec)) {
      if (entry.is_regular_file(ec) && HasPgmExtension(entry.path().filename().string()))
        files_.push_back(entry.path().string());
    }
    if (ec)
      return Fail(-EIO, "images:%s: cannot list directory: %s", target_.c_str(),
                  ec.message().c_str());
    std::sort(files_.begin(), files_.end());
    count_ = files_.size();
    if (count_ == 0)
      return Fail(-ENOENT, "images:%s: directory has no .pgm files", target_.c_str());
  } else if (FileExists(target_.c_str())) {
    files_.push_back(target_);
    count_ = 1;
  } else {
    return Fail(-ENOENT, "images:%s: no such file, directory or %%d pattern", target_.c_str());
  }

  if (options_.start_index >= 0 && !pattern_)
    return Fail(-EINVAL,
                "images:%s: start=%d applies to a %%d pattern only (a directory or a file "
                "plays from its first image)",
                target_.c_str(), options_.start_index);

  // The first image fixes the stream geometry (open() may allocate; grab() does not).
  const char* first = PathOf(0);
  struct stat st {};
  if (::stat(first, &st) != 0)
    return Fail(-errno, "%s: cannot stat: %s", first, std::strerror(errno));
  // No PGM this reads is larger (65535 x 65535 16-bit samples): a bigger (sparse) file is not
  // one, and reading it whole ended in bad_alloc.
  constexpr std::uint64_t kMaxPgmBytes = kMaxHeaderBytes + 65535ull * 65535ull * 2ull;
  if (static_cast<std::uint64_t>(st.st_size) > kMaxPgmBytes)
    return Fail(-EFBIG, "%s: %lld bytes, more than a PGM of 65535 x 65535 16-bit pixels", first,
                static_cast<long long>(st.st_size));
  std::vector<std::uint8_t> whole;
  try {
    whole.resize(static_cast<std::size_t>(st.st_size) + 1);
  } catch (const std::bad_alloc&) {
    return Fail(-ENOMEM, "%s: no memory to read its %lld bytes", first,
                static_cast<long long>(st.st_size));
  }
  std::size_t file_size = 0;
  PgmInfo pi;
  char why[160];
  if (int rc = ReadPgmFile(first, whole.data(), whole.size(), &file_size, &pi, why, sizeof(why));
      rc != 0)
    return Fail(rc, "%s: %s", first, why);
  if (pi.data_offset > kMaxHeaderBytes)  // grab() reads each file into header room + pixels
    return Fail(-EFBIG, "%s: PGM header of %zu bytes (comments), at most %zu", first,
                pi.data_offset, kMaxHeaderBytes);
  info_.native_width = pi.width;
  info_.native_height = pi.height;
  maxval_ = pi.maxval;
  info_.model = "PGM sequence";
  config_ = StreamConfig{};
  config_.width = info_.native_width;
  config_.height = info_.native_height;
  config_.frame_rate_hz = options_.rate_hz;
  stats_ = SourceStats{};
  reason_[0] = '\0';
  state_ = SourceState::kOpen;
  return 0;
}

int ImagesSource::configure(StreamConfig& config, std::vector<std::string>* adjustments) {
  if (int rc = BeginConfigure(config); rc != 0) return rc;
  const int w = info_.native_width, h = info_.native_height;
  if (config.width != 0 && config.width != w)
    ReportAdjustment(adjustments, "width", std::to_string(config.width),
                     std::to_string(w) + " (the images' size)");
  if (config.height != 0 && config.height != h)
    ReportAdjustment(adjustments, "height", std::to_string(config.height),
                     std::to_string(h) + " (the images' size)");
  config.width = w;
  config.height = h;
  if (config.pixel_format == PixelFormat::kGrey16 && maxval_ <= 255) {
    ReportAdjustment(adjustments, "pixel_format", "grey16", "grey8 (8-bit images)");
    config.pixel_format = PixelFormat::kGrey8;
  }
  if (config.frame_rate_hz > 0.0 && config.frame_rate_hz != options_.rate_hz)
    ReportAdjustment(adjustments, "frame_rate_hz", FormatValue(config.frame_rate_hz),
                     FormatValue(options_.rate_hz) + " (the URI's rate option)");
  config.frame_rate_hz = options_.rate_hz;
  if (config.exposure_us >= 0.0)
    ReportAdjustment(adjustments, "exposure_us", FormatValue(config.exposure_us),
                     "ignored (image files have no such control)");
  if (config.gain_db >= 0.0)
    ReportAdjustment(adjustments, "gain_db", FormatValue(config.gain_db),
                     "ignored (image files have no such control)");
  config.exposure_us = -1.0;
  config.gain_db = -1.0;
  if (config.trigger != TriggerMode::kFreeRun) {
    ReportAdjustment(adjustments, "trigger", TriggerModeName(config.trigger), "free-run");
    config.trigger = TriggerMode::kFreeRun;
  }
  config_ = config;
  state_ = SourceState::kConfigured;
  return 0;
}

int ImagesSource::start() {
  if (state_ == SourceState::kOpen) {
    StreamConfig c = config_;
    if (int rc = configure(c, nullptr); rc != 0) return rc;
  }
  if (state_ != SourceState::kConfigured)
    return Fail(-EPIPE, "start() needs a configured source (state %s)", SourceStateName(state_));
  // Room for 16-bit samples even when the first image has 8: the images of a sequence may mix
  // depths (each is converted on its own), and a 16-bit one after an 8-bit first did not fit.
  file_capacity_ = kMaxHeaderBytes + static_cast<std::size_t>(info_.native_width) *
                                         static_cast<std::size_t>(info_.native_height) * 2;
  file_buffer_.reset(new std::uint8_t[file_capacity_]);
  next_ = 0;
  sequence_ = 0;
  taken_ = 0;
  start_ns_ = MonotonicNs();
  state_ = SourceState::kRunning;
  return 0;
}

int ImagesSource::grab(FrameSlot& slot, int timeout_ms) {
  if (state_ == SourceState::kEnded)
    return Fail(-ENODATA, "images:%s: end of sequence", target_.c_str());
  if (state_ != SourceState::kRunning)
    return Fail(-EPIPE, "grab() needs a running source (state %s)", SourceStateName(state_));
  if (!PrepareSlot(slot))
    return Fail(-ENOSPC, "slot of %zu bytes is smaller than a %zu-byte frame", slot.capacity,
                frame_bytes());
  if (next_ >= count_) {
    if (!options_.loop) {
      state_ = SourceState::kEnded;
      return Fail(-ENODATA, "images:%s: end of sequence after %zu images", target_.c_str(), count_);
    }
    next_ = 0;
  }
  if (options_.rate_hz > 0.0) {
    const std::int64_t now = MonotonicNs();
    const std::int64_t target =
        start_ns_ + static_cast<std::int64_t>(static_cast<double>(taken_) * 1e9 / options_.rate_hz);
    const std::int64_t timeout_ns = static_cast<std::int64_t>(timeout_ms) * 1000000LL;
    if (target - now > timeout_ns) {
      SleepUntilNs(now + timeout_ns);
      ++stats_.timeouts;
      return Fail(-ETIMEDOUT, "no frame within %d ms (rate %.3f Hz)", timeout_ms, options_.rate_hz);
    }
    SleepUntilNs(target);
  }
  const std::size_t index = next_++;
  ++taken_;  // good or bad, each image takes its slot of the rate
  const char* path = PathOf(index);
  PgmInfo pi;
  std::size_t size = 0;
  char why[160];
  if (int rc = ReadPgmFile(path, file_buffer_.get(), file_capacity_, &size, &pi, why, sizeof(why));
      rc != 0) {
    ++stats_.bad;
    return Fail(-EBADMSG, "%s: %s", path, why);
  }
  if (pi.width != config_.width || pi.height != config_.height) {
    ++stats_.bad;
    return Fail(-EBADMSG, "%s: image is %dx%d, the sequence is %dx%d", path, pi.width, pi.height,
                config_.width, config_.height);
  }
  const std::uint8_t* src = file_buffer_.get() + pi.data_offset;
  const int w = pi.width, h = pi.height;
  const int bits = std::bit_width(static_cast<unsigned>(pi.maxval));
  if (pi.bytes_per_sample() == 1) {
    // A PGM of maxval 15 read as 0..15 of 255 looked 17 times too dark: fewer than 8 bits go to
    // the top of the byte, in place in our buffer.
    if (bits < 8) {
      std::uint8_t* p = file_buffer_.get() + pi.data_offset;
      Grey8Msb(p, w, w, h, bits, p, w);
    }
    if (config_.pixel_format == PixelFormat::kGrey8)
      CopyGrey8(src, w, w, h, slot.data, slot.stride);
    else
      Grey8ToGrey16(src, w, w, h, slot.data, slot.stride);
  } else {
    // Big-endian samples with maxval's bit depth: swap in place (our buffer) to little-endian.
    std::uint8_t* p = file_buffer_.get() + pi.data_offset;
    const std::size_t n = pi.data_bytes();
    for (std::size_t i = 0; i + 1 < n; i += 2)
      std::swap(p[i], p[i + 1]);
    if (config_.pixel_format == PixelFormat::kGrey8) {
      Grey16ToGrey8(src, static_cast<std::ptrdiff_t>(w) * 2, w, h, bits < 8 ? 8 : bits, slot.data,
                    slot.stride);
    } else {
      Grey16ToGrey16Msb(src, static_cast<std::ptrdiff_t>(w) * 2, w, h, bits, slot.data,
                        slot.stride);
    }
  }
  slot.frame_id = pattern_ ? static_cast<std::uint64_t>(first_index_) + index : index;
  slot.timestamp_ns = MonotonicNs();
  slot.sequence = sequence_++;
  ++stats_.delivered;
  return 0;
}

int ImagesSource::stop() {
  if (state_ == SourceState::kRunning || state_ == SourceState::kEnded)
    state_ = SourceState::kConfigured;
  file_buffer_.reset();
  return 0;
}

void ImagesSource::close() {
  stop();
  files_.clear();
  state_ = SourceState::kClosed;
}

}  // namespace tribors::camera
