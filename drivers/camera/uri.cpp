#include "drivers/camera/uri.hpp"

#include <cerrno>
#include <charconv>
#include <filesystem>

#include "core/util/printable.hpp"
#include "drivers/camera/gige_source.hpp"
#include "drivers/camera/images_source.hpp"
#include "drivers/camera/replay_source.hpp"
#include "drivers/camera/v4l2_source.hpp"

namespace tribors::camera {
namespace {

constexpr const char* kSchemes = "replay, images, v4l2 or gige";

// 'text', control characters escaped (a message stays one line).
std::string Quote(std::string_view text) {
  std::string quoted(1, '\'');
  quoted += EscapeControl(text);
  quoted.push_back('\'');
  return quoted;
}

bool ParseBool(const std::string& v, bool* out) {
  if (v == "1" || v == "true" || v == "yes" || v == "on") {
    *out = true;
    return true;
  }
  if (v == "0" || v == "false" || v == "no" || v == "off") {
    *out = false;
    return true;
  }
  return false;
}

bool ParseInt(const std::string& v, long lo, long hi, long* out) {
  long value = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), value);
  if (ec != std::errc() || end != v.data() + v.size() || value < lo || value > hi) return false;
  *out = value;
  return true;
}

// A plain decimal number, as ParseInt takes integers: from_chars takes no leading space, '+' or
// hexadecimal ("speed= 2" and "speed=0x2" were read as 2 by strtod), and its result does not
// depend on the locale.
bool ParseDouble(const std::string& v, double lo, double hi, double* out) {
  double value = 0.0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), value);
  if (ec != std::errc() || end != v.data() + v.size() || !(value >= lo) || !(value <= hi))
    return false;
  *out = value;
  return true;
}

// Checks every option key against `known`; returns false with an error for the first unknown.
bool CheckKeys(std::string_view uri, const SourceUri& u, std::initializer_list<const char*> known,
               std::string* error) {
  for (const auto& [key, value] : u.options) {
    bool ok = false;
    for (const char* k : known)
      ok = ok || key == k;
    if (!ok) {
      std::string list;
      for (const char* k : known) {
        if (!list.empty()) list.append(", ");
        list.append(k);
      }
      *error = "camera URI " + Quote(uri) + ": unknown option " + Quote(key) + " for " + u.scheme +
               ": (expected " + (list.empty() ? std::string("no options") : list) + ")";
      return false;
    }
  }
  return true;
}

std::string BadValue(std::string_view uri, const std::string& key, const std::string& value,
                     const char* expected) {
  return "camera URI " + Quote(uri) + ": option " + key + "=" + Quote(value) + ": expected " +
         expected;
}

}  // namespace

SourceFileUse SourceReadsFile(const SourceUri& uri, const std::string& path) {
  namespace fs = std::filesystem;
  if (path.empty() || (uri.scheme != "replay" && uri.scheme != "images")) return {};
  auto resolved = [](const fs::path& p) {
    std::error_code ec;
    const fs::path r = fs::weakly_canonical(p.empty() ? fs::path(".") : p, ec);
    return ec ? p.lexically_normal() : r;
  };
  auto same = [&](const fs::path& a, const fs::path& b) {
    std::error_code ec;
    return (fs::equivalent(a, b, ec) && !ec) || resolved(a) == resolved(b);
  };
  if (uri.scheme == "replay")
    return same(path, uri.target)
               ? SourceFileUse{SourceFileUse::kReads, "the replay camera's recording"}
               : SourceFileUse{};
  std::error_code ec;
  fs::path dir;
  std::string ext;
  if (fs::is_directory(uri.target, ec)) {
    dir = uri.target;
    ext = ".pgm";
  } else if (uri.target.find('%') != std::string::npos) {
    dir = fs::path(uri.target).parent_path();
    ext = fs::path(uri.target).extension().string();
  } else {
    return same(path, uri.target)
               ? SourceFileUse{SourceFileUse::kReads, "the images camera's image"}
               : SourceFileUse{};
  }
  const fs::path p(path);
  if (p.extension() == ext && resolved(p.parent_path()) == resolved(dir))
    return {SourceFileUse::kAmongIts, "the images camera's " + ext + " files"};
  return {};
}

const std::string* SourceUri::option(std::string_view key) const {
  for (const auto& [k, v] : options)
    if (k == key) return &v;
  return nullptr;
}

int ParseSourceUri(std::string_view text, SourceUri* out, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = "camera URI " + Quote(text) + ": " + message;
    return -EINVAL;
  };
  if (text.empty()) return fail("empty (expected <scheme>:<target>, e.g. replay:/path/run.trrec)");
  // A newline or a NUL from a config string is a typo, and a NUL would cut the path short where
  // the source opens it.
  if (const std::size_t i = FirstControl(text); i != std::string_view::npos)
    return fail("control character " + Quote(text.substr(i, 1)) + " at byte " + std::to_string(i) +
                " (expected printable text)");
  const auto colon = text.find(':');
  if (colon == std::string_view::npos)
    return fail("no scheme (expected <scheme>:<target> with scheme " + std::string(kSchemes) + ")");
  SourceUri u;
  u.scheme = std::string(text.substr(0, colon));
  if (u.scheme != "replay" && u.scheme != "images" && u.scheme != "v4l2" && u.scheme != "gige")
    return fail("unknown scheme " + Quote(u.scheme) + " (expected " + kSchemes + ")");
  std::string_view rest = text.substr(colon + 1);
  const auto q = rest.find('?');
  u.target = std::string(rest.substr(0, q));
  if (u.target.empty()) {
    const char* what = u.scheme == "gige"   ? "a camera serial, IP address or device id"
                       : u.scheme == "v4l2" ? "a device node such as /dev/video0"
                                            : "a file or directory path";
    return fail(std::string("missing target after '") + u.scheme + ":' (expected " + what + ")");
  }
  if (q != std::string_view::npos) {
    std::string_view query = rest.substr(q + 1);
    if (query.empty()) return fail("empty option list after '?'");
    while (!query.empty()) {
      const auto amp = query.find('&');
      std::string_view pair = query.substr(0, amp);
      const auto eq = pair.find('=');
      if (eq == std::string_view::npos || eq == 0 || eq + 1 == pair.size())
        return fail("malformed option " + Quote(pair) + " (expected key=value)");
      std::string key(pair.substr(0, eq));
      if (u.option(key) != nullptr) return fail("option " + Quote(key) + " given twice");
      u.options.emplace_back(std::move(key), std::string(pair.substr(eq + 1)));
      if (amp == std::string_view::npos) break;
      query = query.substr(amp + 1);
      if (query.empty()) return fail("trailing '&'");
    }
  }
  *out = std::move(u);
  return 0;
}

std::unique_ptr<FrameSource> CreateFrameSource(std::string_view uri, std::string* error) {
  std::string local_error;
  if (error == nullptr) error = &local_error;
  SourceUri u;
  if (ParseSourceUri(uri, &u, error) != 0) return nullptr;
  const std::string full(uri);

  if (u.scheme == "replay") {
    if (!CheckKeys(uri, u, {"pace", "loop", "speed", "max_gap"}, error)) return nullptr;
    ReplayOptions options;
    if (const auto* v = u.option("pace")) {
      if (*v == "recorded") {
        options.pace = ReplayPace::kRecorded;
      } else if (*v == "fast") {
        options.pace = ReplayPace::kFast;
      } else {
        *error = BadValue(uri, "pace", *v, "recorded or fast");
        return nullptr;
      }
    }
    if (const auto* v = u.option("loop"); v && !ParseBool(*v, &options.loop)) {
      *error = BadValue(uri, "loop", *v, "0 or 1");
      return nullptr;
    }
    if (const auto* v = u.option("speed"); v && !ParseDouble(*v, 0.01, 100.0, &options.speed)) {
      *error = BadValue(uri, "speed", *v, "a factor in [0.01, 100]");
      return nullptr;
    }
    if (const auto* v = u.option("max_gap"); v && !ParseDouble(*v, 0.0, 1e6, &options.max_gap_s)) {
      *error = BadValue(uri, "max_gap", *v, "seconds in [0, 1e6] (0: wait out any gap)");
      return nullptr;
    }
    return std::make_unique<ReplaySource>(u.target, options, full);
  }
  if (u.scheme == "images") {
    if (!CheckKeys(uri, u, {"rate", "loop", "start"}, error)) return nullptr;
    ImagesOptions options;
    // A rate below 0.001 Hz (1e-300) made the frame times infinite.
    if (const auto* v = u.option("rate"); v && (!ParseDouble(*v, 0.0, 10000.0, &options.rate_hz) ||
                                                (options.rate_hz > 0 && options.rate_hz < 0.001))) {
      *error = BadValue(uri, "rate", *v,
                        "frames per second in [0.001, 10000], or 0 (as fast as possible)");
      return nullptr;
    }
    if (const auto* v = u.option("loop"); v && !ParseBool(*v, &options.loop)) {
      *error = BadValue(uri, "loop", *v, "0 or 1");
      return nullptr;
    }
    long start = 0;
    if (const auto* v = u.option("start")) {
      if (!ParseInt(*v, 0, 100000000, &start)) {
        *error = BadValue(uri, "start", *v, "a first index >= 0");
        return nullptr;
      }
      options.start_index = static_cast<int>(start);
    }
    return std::make_unique<ImagesSource>(u.target, options, full);
  }
  if (u.scheme == "v4l2") {
    if (!CheckKeys(uri, u, {"format"}, error)) return nullptr;
    V4l2Options options;
    if (const auto* v = u.option("format")) {
      if (*v == "auto") {
        options.format = V4l2Format::kAuto;
      } else if (*v == "grey") {
        options.format = V4l2Format::kGrey;
      } else if (*v == "y16") {
        options.format = V4l2Format::kY16;
      } else if (*v == "yuyv") {
        options.format = V4l2Format::kYuyv;
      } else {
        *error = BadValue(uri, "format", *v, "auto, grey, y16 or yuyv");
        return nullptr;
      }
    }
    if (u.target.rfind("/dev/", 0) != 0) {
      *error = "camera URI " + Quote(uri) + ": expected a device node under /dev/, got " +
               Quote(u.target);
      return nullptr;
    }
    return std::make_unique<V4l2Source>(u.target, options, full);
  }
  // gige
  if (!CheckKeys(uri, u, {"format", "packet_size", "resend", "reconnect_ms", "reconnect_max_ms"},
                 error))
    return nullptr;
  GigeOptions options;
  if (const auto* v = u.option("format")) {
    if (*v == "auto") {
      options.camera_format = GigeFormat::kAuto;
    } else if (*v == "mono8") {
      options.camera_format = GigeFormat::kMono8;
    } else if (*v == "mono10") {
      options.camera_format = GigeFormat::kMono10;
    } else if (*v == "mono12") {
      options.camera_format = GigeFormat::kMono12;
    } else if (*v == "mono16") {
      options.camera_format = GigeFormat::kMono16;
    } else {
      *error = BadValue(uri, "format", *v, "auto, mono8, mono10, mono12 or mono16");
      return nullptr;
    }
  }
  long value = 0;
  if (const auto* v = u.option("packet_size")) {
    if (!ParseInt(*v, 576, 16384, &value)) {
      *error = BadValue(uri, "packet_size", *v, "bytes in [576, 16384]");
      return nullptr;
    }
    options.packet_size = static_cast<int>(value);
  }
  if (const auto* v = u.option("resend"); v && !ParseBool(*v, &options.packet_resend)) {
    *error = BadValue(uri, "resend", *v, "0 or 1");
    return nullptr;
  }
  if (const auto* v = u.option("reconnect_ms")) {
    if (!ParseInt(*v, 1, 600000, &value)) {
      *error = BadValue(uri, "reconnect_ms", *v, "milliseconds in [1, 600000]");
      return nullptr;
    }
    options.reconnect_initial_ms = static_cast<int>(value);
  }
  if (const auto* v = u.option("reconnect_max_ms")) {
    if (!ParseInt(*v, 1, 600000, &value)) {
      *error = BadValue(uri, "reconnect_max_ms", *v, "milliseconds in [1, 600000]");
      return nullptr;
    }
    options.reconnect_max_ms = static_cast<int>(value);
  }
  if (options.reconnect_max_ms < options.reconnect_initial_ms) {
    *error = "camera URI " + Quote(uri) + ": reconnect_max_ms must be >= reconnect_ms";
    return nullptr;
  }
  return std::make_unique<GigeSource>(u.target, options, full);
}

}  // namespace tribors::camera
