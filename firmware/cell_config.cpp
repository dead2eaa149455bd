#include "firmware/cell_config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <string_view>
#include <utility>

#include "core/geometry/pose.hpp"
#include "core/util/printable.hpp"
#include "drivers/camera/uri.hpp"
#include "tools/common/file_checks.hpp"

namespace tribors::cell {

const char* ToString(TriggerSource source) {
  switch (source) {
    case TriggerSource::kFreeRun:
      return "free_run";
    case TriggerSource::kModbus:
      return "modbus";
    case TriggerSource::kGpio:
      return "gpio";
    case TriggerSource::kCamera:
      return "camera";
  }
  return "unknown";
}

namespace {

using Names = std::initializer_list<std::string_view>;

const Names kTriggerNames = {"free_run", "modbus", "gpio", "camera"};
const Names kCameraTriggerNames = {"free_run", "software", "hardware"};
const Names kWordOrderNames = {"high_first", "low_first"};
const Names kBackendNames = {"none", "gpiod"};
const Names kEdgeNames = {"rising", "falling", "both"};
const Names kLevelNames = {"error", "warn", "info", "debug"};
const Names kSelectNames = {"all", "rejects"};  ///< SaveSelect order
/// The output keys of [gpio], in io::GpioOutput order.
const Names kOutputNames = {"ready", "busy", "pass", "reject", "fault"};
static_assert(static_cast<int>(io::GpioOutput::kCount) == 5, "kOutputNames lists every output");
constexpr int kMaxInt = std::numeric_limits<int>::max();
constexpr double kRotationTolerance = 1e-6;

std::string Join(Names names) {
  std::string out;
  for (std::string_view n : names) {
    if (!out.empty()) out.append(", ");
    out.append(n);
  }
  return out;
}

const char* TypeName(toml::node_type type) {
  switch (type) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a floating-point number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

std::string Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v < 0 ? "-inf" : "inf";
  if (v == std::trunc(v) && std::abs(v) < 1e15) return std::to_string(static_cast<std::int64_t>(v));
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string Num(std::int64_t v) {
  return std::to_string(v);
}

/// 3 significant digits, for deviations ("differs from I by 0.3").
std::string Short(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string Quoted(std::string_view s) {
  std::string out(1, '"');
  out.append(s);
  out.push_back('"');
  return out;
}

std::uint32_t LineOf(const toml::node* node) {
  return node ? node->source().begin.line : 0;
}

/// Relative paths join `base` (lexically normal); absolute and empty paths are unchanged.
std::string ResolvePath(const std::string& base, const std::string& path) {
  if (path.empty()) return path;
  const std::filesystem::path p(path);
  if (p.is_absolute()) return path;
  if (base.empty()) return p.lexically_normal().string();
  return (std::filesystem::path(base) / p).lexically_normal().string();
}

/// For `replay:` and `images:` URIs the target (up to '?') is a path: resolved like the others.
std::string ResolveUri(const std::string& base, const std::string& uri) {
  const auto colon = uri.find(':');
  if (colon == std::string::npos) return uri;
  const std::string_view scheme(uri.data(), colon);
  if (scheme != "replay" && scheme != "images") return uri;
  const auto q = uri.find('?', colon + 1);
  const std::string target =
      uri.substr(colon + 1, q == std::string::npos ? std::string::npos : q - colon - 1);
  if (target.empty()) return uri;
  std::string out = uri.substr(0, colon + 1) + ResolvePath(base, target);
  if (q != std::string::npos) out.append(uri.substr(q));
  return out;
}

/// A table of the file (or an absent one: table null, line 0) and its dotted name.
struct Section {
  const toml::table* table = nullptr;
  std::string name;  ///< "camera", "gpio.trigger"; empty for the root
  std::uint32_t line = 0;

  [[nodiscard]] const toml::node* Get(std::string_view key) const {
    return table ? table->get(key) : nullptr;
  }
  [[nodiscard]] bool Has(std::string_view key) const { return Get(key) != nullptr; }
  [[nodiscard]] std::string Key(std::string_view key) const {
    return name.empty() ? std::string(key) : name + "." + std::string(key);
  }
};

class Parser {
 public:
  Parser(std::string file, std::string base_dir, std::string* error)
      : file_(std::move(file)), base_(std::move(base_dir)), error_(error) {}

  bool Parse(const toml::table& root, CellConfig* c);

 private:
  bool Fail(std::uint32_t line, std::string_view key, std::string_view what) {
    if (error_) {
      // A quoted key ("a\nb" = 1) or the file name can carry control characters: escaped, the
      // message stays one line.
      std::string message = file_ + ":" + std::to_string(line) + ": ";
      if (!key.empty()) message.append(key).append(": ");
      message.append(what);
      *error_ = EscapeControl(message);
    }
    return false;
  }
  bool FailAt(const toml::node* node, std::string_view key, std::string_view what) {
    return Fail(LineOf(node), key, what);
  }
  bool TypeError(const toml::node* node, std::string_view key, std::string_view expected) {
    return FailAt(node, key,
                  "expected " + std::string(expected) + ", got " + TypeName(node->type()));
  }

  /// Every key of `s` must be in `known`; the first unknown one in the file is reported.
  bool Keys(const Section& s, Names known, bool tables = false) {
    if (!s.table) return true;
    const toml::node* bad = nullptr;
    std::string bad_key;
    std::uint32_t bad_line = 0;
    for (auto&& [k, v] : *s.table) {
      if (std::find(known.begin(), known.end(), k.str()) != known.end()) continue;
      const std::uint32_t line = k.source().begin.line ? k.source().begin.line : LineOf(&v);
      if (!bad || line < bad_line) {
        bad = &v;
        bad_key = std::string(k.str());
        bad_line = line;
      }
    }
    if (!bad) return true;
    const bool is_table = tables && bad->is_table();
    return Fail(bad_line, s.Key(bad_key),
                std::string(is_table ? "unknown table" : "unknown key") +
                    " (expected one of: " + Join(known) + ")");
  }

  bool Table(const Section& parent, std::string_view key, Section* out) {
    out->name = parent.Key(key);
    out->table = nullptr;
    out->line = 0;
    const toml::node* n = parent.Get(key);
    if (!n) return true;
    if (!n->is_table()) return TypeError(n, out->name, "a table");
    out->table = n->as_table();
    out->line = LineOf(n);
    return true;
  }

  bool Required(const Section& s, std::string_view key) {
    if (s.Has(key)) return true;
    return Fail(s.line, s.Key(key), "required key missing");
  }

  bool Int(const Section& s, std::string_view key, std::int64_t lo, std::int64_t hi, int* out) {
    const toml::node* n = s.Get(key);
    if (!n) return true;
    return IntNode(n, s.Key(key), lo, hi, out);
  }
  bool IntNode(const toml::node* n, const std::string& name, std::int64_t lo, std::int64_t hi,
               int* out) {
    if (!n->is_integer()) return TypeError(n, name, "an integer");
    const std::int64_t v = n->as_integer()->get();
    if (v < lo || v > hi)
      return FailAt(n, name, Num(v) + " is out of range (" + Num(lo) + ".." + Num(hi) + ")");
    *out = static_cast<int>(v);
    return true;
  }

  /// A number (integer or float) in lo..hi; `special` (if not null) names an extra accepted
  /// value -1, e.g. "-1 = from the model".
  bool Number(const Section& s, std::string_view key, double lo, double hi, double* out,
              const char* special = nullptr) {
    const toml::node* n = s.Get(key);
    if (!n) return true;
    return NumberNode(n, s.Key(key), lo, hi, out, special);
  }
  bool NumberNode(const toml::node* n, const std::string& name, double lo, double hi, double* out,
                  const char* special = nullptr) {
    double v = 0;
    std::string text;
    if (n->is_integer()) {
      v = static_cast<double>(n->as_integer()->get());
      text = Num(n->as_integer()->get());
    } else if (n->is_floating_point()) {
      v = n->as_floating_point()->get();
      text = Num(v);
    } else {
      return TypeError(n, name, "a number");
    }
    const bool ok = (v >= lo && v <= hi) || (special && v == -1.0);
    if (!ok) {
      std::string range = Num(lo) + ".." + Num(hi);
      if (special) range = std::string(special) + ", or " + range;
      return FailAt(n, name, text + " is out of range (" + range + ")");
    }
    *out = v;
    return true;
  }

  bool Bool(const Section& s, std::string_view key, bool* out) {
    const toml::node* n = s.Get(key);
    if (!n) return true;
    if (!n->is_boolean()) return TypeError(n, s.Key(key), "a boolean");
    *out = n->as_boolean()->get();
    return true;
  }

  bool String(const Section& s, std::string_view key, std::string* out, bool allow_empty) {
    const toml::node* n = s.Get(key);
    if (!n) return true;
    return StringNode(n, s.Key(key), out, allow_empty);
  }
  bool StringNode(const toml::node* n, const std::string& name, std::string* out,
                  bool allow_empty) {
    if (!n->is_string()) return TypeError(n, name, "a string");
    const std::string& v = n->as_string()->get();
    if (v.empty() && !allow_empty) return FailAt(n, name, "must not be empty");
    // A "\n" or "\u0000" in a path or a URI is a typo, and a NUL would cut a path short where
    // it is opened: the file named would not be the file read. (Fail() escapes the message.)
    if (const std::size_t i = FirstControl(v); i != std::string::npos)
      return FailAt(n, name,
                    Quoted(v) + ": control character \"" + v.substr(i, 1) + "\" at byte " +
                        std::to_string(i) + " (expected printable text)");
    *out = v;
    return true;
  }

  /// A string that must be one of `names`; `index` gets its position.
  bool Enum(const Section& s, std::string_view key, Names names, int* index) {
    const toml::node* n = s.Get(key);
    if (!n) return true;
    const std::string name = s.Key(key);
    if (!n->is_string()) return TypeError(n, name, "a string (one of " + Join(names) + ")");
    const std::string& v = n->as_string()->get();
    int i = 0;
    for (std::string_view candidate : names) {
      if (candidate == v) {
        *index = i;
        return true;
      }
      ++i;
    }
    return FailAt(n, name, Quoted(v) + " is not one of " + Join(names));
  }

  bool Array(const Section& s, std::string_view key, const toml::array** out) {
    *out = nullptr;
    const toml::node* n = s.Get(key);
    if (!n) return true;
    if (!n->is_array()) return TypeError(n, s.Key(key), "an array");
    *out = n->as_array();
    return true;
  }

  /// recognition.region: [] (the whole frame) or [x, y, width, height] in pixels, x and y >= 0,
  /// width and height >= SearchRegion::kMinSide (the frame size is checked at start, against the
  /// calibration).
  bool Region(const Section& s, SearchRegion* out) {
    const toml::array* a = nullptr;
    if (!Array(s, "region", &a)) return false;
    if (!a) return true;
    const std::string name = s.Key("region");
    if (a->empty()) {
      *out = SearchRegion{};
      return true;
    }
    if (a->size() != 4)
      return FailAt(a, name,
                    std::to_string(a->size()) +
                        " entries, expected [x, y, width, height] in pixels or [] (whole frame)");
    int v[4];
    for (std::size_t i = 0; i < 4; ++i)
      if (!IntNode(a->get(i), Elem(name, i), i < 2 ? 0 : SearchRegion::kMinSide, 65535, &v[i]))
        return false;
    *out = SearchRegion{v[0], v[1], v[2], v[3]};
    return true;
  }

  static std::string Elem(const std::string& name, std::size_t i) {
    return name + "[" + std::to_string(i) + "]";
  }

  bool StringList(const Section& s, std::string_view key, std::size_t min, std::size_t max,
                  std::vector<std::string>* out) {
    const toml::array* a = nullptr;
    if (!Array(s, key, &a)) return false;
    if (!a) return true;
    const std::string name = s.Key(key);
    if (a->size() < min || a->size() > max)
      return FailAt(a, name,
                    std::to_string(a->size()) + " entries, expected " + std::to_string(min) + ".." +
                        std::to_string(max));
    std::vector<std::string> values;
    for (std::size_t i = 0; i < a->size(); ++i) {
      std::string v;
      if (!StringNode(a->get(i), Elem(name, i), &v, false)) return false;
      values.push_back(std::move(v));
    }
    *out = std::move(values);
    return true;
  }

  /// Exactly `count` numbers, each in lo..hi. `present` tells whether the key was there.
  bool NumberArray(const Section& s, std::string_view key, std::size_t count, double lo, double hi,
                   double* out, bool* present) {
    const toml::array* a = nullptr;
    if (!Array(s, key, &a)) return false;
    *present = a != nullptr;
    if (!a) return true;
    const std::string name = s.Key(key);
    if (a->size() != count)
      return FailAt(
          a, name,
          "expected " + std::to_string(count) + " numbers, got " + std::to_string(a->size()));
    for (std::size_t i = 0; i < count; ++i)
      if (!NumberNode(a->get(i), Elem(name, i), lo, hi, &out[i])) return false;
    return true;
  }

  /// A GPIO line: inline table { offset = N, active_low = B } or { name = "X", active_low = B }.
  bool Line(const Section& gpio, std::string_view key, io::GpioLineConfig* out) {
    const toml::node* n = gpio.Get(key);
    if (!n) return true;
    const std::string name = gpio.Key(key);
    if (!n->is_table())
      return TypeError(n, name, "an inline table { offset = N } or { name = \"LINE\" }");
    Section s{n->as_table(), name, LineOf(n)};
    if (!Keys(s, {"offset", "name", "active_low"})) return false;
    io::GpioLineConfig line;
    if (!Int(s, "offset", 0, 1023, &line.offset)) return false;
    if (!String(s, "name", &line.name, false)) return false;
    if (!Bool(s, "active_low", &line.active_low)) return false;
    if (s.Has("offset") && s.Has("name")) return FailAt(n, name, "give offset or name, not both");
    if (!s.Has("offset") && !s.Has("name"))
      return FailAt(n, name, "expected offset = N or name = \"LINE\"");
    *out = line;
    return true;
  }

  bool Camera(const Section& root, CellConfig* c);
  bool Backoff(const Section& s, const CameraSettings& cam);
  bool Calibration(const Section& root, CellConfig* c);
  bool Model(const Section& root, CellConfig* c);
  bool Recognition(const Section& root, CellConfig* c);
  bool Trigger(const Section& root, CellConfig* c);
  bool Modbus(const Section& root, CellConfig* c);
  bool Gpio(const Section& root, CellConfig* c);
  bool Cell(const Section& root, CellConfig* c);
  bool Realtime(const Section& root, CellConfig* c);
  bool Logging(const Section& root, CellConfig* c);
  bool Recording(const Section& root, CellConfig* c);
  bool Overlay(const Section& root, CellConfig* c);
  bool CrossChecks(const Section& root, CellConfig* c);
  static std::uint32_t DriverLine(const Section& root, const std::string& message,
                                  std::uint32_t fallback);

  std::string file_;
  std::string base_;
  std::string* error_;
  // Remembered for the checks that span sections.
  Section camera_, model_, trigger_, modbus_, gpio_, recording_;
  int camera_trigger_ = -1;  ///< index into kCameraTriggerNames; -1 = not given
};

bool Parser::Parse(const toml::table& root_table, CellConfig* c) {
  const Section root{&root_table, "", 1};
  if (!Keys(root,
            {"camera", "calibration", "model", "recognition", "trigger", "modbus", "gpio", "cell",
             "realtime", "logging", "recording", "overlay"},
            true))
    return false;
  return Camera(root, c) && Calibration(root, c) && Model(root, c) && Recognition(root, c) &&
         Trigger(root, c) && Modbus(root, c) && Gpio(root, c) && Cell(root, c) &&
         Realtime(root, c) && Logging(root, c) && Recording(root, c) && Overlay(root, c) &&
         CrossChecks(root, c);
}

bool Parser::Camera(const Section& root, CellConfig* c) {
  Section& s = camera_;
  if (!Table(root, "camera", &s)) return false;
  if (!Keys(s, {"uri", "exposure_us", "gain_db", "trigger", "trigger_line", "frame_rate_hz",
                "buffer_count", "timeout_ms", "reconnect_initial_ms", "reconnect_max_ms"}))
    return false;
  CameraSettings& cam = c->camera;
  if (!Required(s, "uri") || !String(s, "uri", &cam.uri, false)) return false;
  cam.uri = ResolveUri(base_, cam.uri);
  std::string uri_error;
  if (!camera::CreateFrameSource(cam.uri, &uri_error))
    return FailAt(s.Get("uri"), s.Key("uri"), uri_error);
  return Number(s, "exposure_us", 1, 1e7, &cam.exposure_us, "-1 = leave the camera's setting") &&
         Number(s, "gain_db", 0, 60, &cam.gain_db, "-1 = leave the camera's setting") &&
         Enum(s, "trigger", kCameraTriggerNames, &camera_trigger_) &&
         Int(s, "trigger_line", 0, 15, &cam.trigger_line) &&
         Number(s, "frame_rate_hz", 0, 1000, &cam.frame_rate_hz) &&
         Int(s, "buffer_count", 2, 64, &cam.buffer_count) &&
         Int(s, "timeout_ms", 1, 60000, &cam.timeout_ms) &&
         Int(s, "reconnect_initial_ms", 10, 60000, &cam.reconnect_initial_ms) &&
         Int(s, "reconnect_max_ms", 10, 60000, &cam.reconnect_max_ms) && Backoff(s, cam);
}

bool Parser::Backoff(const Section& s, const CameraSettings& cam) {
  // Camera reconnect backoff: initial <= max.
  if (cam.reconnect_initial_ms > cam.reconnect_max_ms) {
    if (s.Has("reconnect_initial_ms") && !s.Has("reconnect_max_ms"))
      return FailAt(s.Get("reconnect_initial_ms"), s.Key("reconnect_initial_ms"),
                    std::to_string(cam.reconnect_initial_ms) +
                        " is more than camera.reconnect_max_ms (" +
                        std::to_string(cam.reconnect_max_ms) + ")");
    return FailAt(s.Get("reconnect_max_ms"), s.Key("reconnect_max_ms"),
                  std::to_string(cam.reconnect_max_ms) +
                      " is less than camera.reconnect_initial_ms (" +
                      std::to_string(cam.reconnect_initial_ms) + ")");
  }

  return true;
}

bool Parser::Calibration(const Section& root, CellConfig* c) {
  Section s;
  if (!Table(root, "calibration", &s) || !Keys(s, {"file"})) return false;
  if (!Required(s, "file") || !String(s, "file", &c->calibration_file, false)) return false;
  c->calibration_file = ResolvePath(base_, c->calibration_file);
  return true;
}

bool Parser::Model(const Section& root, CellConfig* c) {
  Section& s = model_;
  if (!Table(root, "model", &s) || !Keys(s, {"files", "job"})) return false;
  if (!Required(s, "files") || !StringList(s, "files", 1, 16, &c->model_files)) return false;
  for (auto& f : c->model_files)
    f = ResolvePath(base_, f);
  return Int(s, "job", 0, static_cast<std::int64_t>(c->model_files.size()) - 1, &c->start_job);
}

bool Parser::Recognition(const Section& root, CellConfig* c) {
  Section s;
  if (!Table(root, "recognition", &s)) return false;
  if (!Keys(s, {"time_budget_ms",
                "search_segments",
                "max_hypotheses",
                "stall_hypotheses",
                "batch_triplets",
                "matches_per_triplet",
                "max_segments",
                "min_matched",
                "min_explained",
                "max_residual_px",
                "min_matched_share",
                "min_matched_share_tight",
                "fitted_edges_evidence",
                "fitted_edges_tight_evidence",
                "fitted_edges_tight_residual_px",
                "confident_score",
                "confident_evidence",
                "confident_matched_share",
                "confident_min_matched",
                "distance_margin",
                "min_evidence",
                "min_evidence_tight",
                "min_evidence_tight_matched",
                "max_continuation",
                "min_evidence_margin",
                "start_tilt_rings",
                "region"}))
    return false;
  RecognitionSettings& r = c->recognition;
  if (!Region(s, &r.region)) return false;
  const char* from_model = "-1 = from the model";
  // At most 2 s: a cycle runs on the loop thread between watchdog pings (WatchdogSec=5s).
  if (!(Number(s, "time_budget_ms", 0, 2000, &r.time_budget_ms) &&
        Int(s, "search_segments", 3, 512, &r.search_segments) &&
        Int(s, "max_hypotheses", 1, 4096, &r.max_hypotheses) &&
        Int(s, "stall_hypotheses", 0, 4096, &r.stall_hypotheses) &&
        Int(s, "batch_triplets", 1, 64, &r.batch_triplets) &&
        Int(s, "matches_per_triplet", 1, 16, &r.matches_per_triplet) &&
        Int(s, "max_segments", 16, 65535, &r.max_segments) &&
        Number(s, "min_matched", 1, 1000, &r.min_matched, from_model) &&
        Number(s, "min_explained", 0, 1, &r.min_explained, from_model) &&
        Number(s, "max_residual_px", 0.1, 100, &r.max_residual_px, from_model) &&
        Number(s, "min_matched_share", 0, 1, &r.min_matched_share) &&
        Number(s, "min_matched_share_tight", 0, 1, &r.min_matched_share_tight) &&
        Number(s, "fitted_edges_evidence", 0, 2, &r.fitted_edges_evidence) &&
        Number(s, "fitted_edges_tight_evidence", 0, 2, &r.fitted_edges_tight_evidence) &&
        Number(s, "fitted_edges_tight_residual_px", 0, 10, &r.fitted_edges_tight_residual_px) &&
        Number(s, "confident_score", 0, 1, &r.confident_score) &&
        Number(s, "confident_evidence", 0, 1, &r.confident_evidence) &&
        Number(s, "confident_matched_share", 0, 1, &r.confident_matched_share) &&
        Int(s, "confident_min_matched", 0, 1000, &r.confident_min_matched) &&
        Number(s, "distance_margin", 0, 1, &r.distance_margin) &&
        Number(s, "min_evidence", 0, 1, &r.min_evidence) &&
        Number(s, "min_evidence_tight", 0, 1, &r.min_evidence_tight) &&
        Int(s, "min_evidence_tight_matched", 3, 1000, &r.min_evidence_tight_matched) &&
        Number(s, "max_continuation", 0, 1, &r.max_continuation) &&
        Number(s, "min_evidence_margin", 0, 1, &r.min_evidence_margin) &&
        Int(s, "start_tilt_rings", 0, RecognizerOptions::kMaxStartTiltRings, &r.start_tilt_rings)))
    return false;
  // A count of matched edges: 2.5 was taken as it was (a value no count meets exactly).
  if (r.min_matched != -1 && r.min_matched != std::floor(r.min_matched))
    return FailAt(s.Get("min_matched"), s.Key("min_matched"),
                  Num(r.min_matched) +
                      " is not a whole number (a count of matched edges, or -1 = from the model)");
  if (r.search_segments > r.max_segments) {
    const bool blame_search = s.Has("search_segments");
    return FailAt(
        s.Get(blame_search ? "search_segments" : "max_segments"),
        s.Key(blame_search ? "search_segments" : "max_segments"),
        blame_search
            ? std::to_string(r.search_segments) + " is more than recognition.max_segments (" +
                  std::to_string(r.max_segments) + ")"
            : std::to_string(r.max_segments) + " is less than recognition.search_segments (" +
                  std::to_string(r.search_segments) + ")");
  }
  return true;
}

bool Parser::Trigger(const Section& root, CellConfig* c) {
  Section& s = trigger_;
  if (!Table(root, "trigger", &s) || !Keys(s, {"mode", "overwrite_unacknowledged"})) return false;
  int mode = static_cast<int>(c->trigger);
  if (!Enum(s, "mode", kTriggerNames, &mode)) return false;
  c->trigger = static_cast<TriggerSource>(mode);
  return Bool(s, "overwrite_unacknowledged", &c->overwrite_unacknowledged);
}

bool Parser::Modbus(const Section& root, CellConfig* c) {
  Section& s = modbus_;
  if (!Table(root, "modbus", &s)) return false;
  if (!Keys(s, {"enabled", "listen_address", "port", "max_clients", "allowed_clients", "word_order",
                "unit_id", "idle_timeout_ms"}))
    return false;
  io::ModbusServerOptions& m = c->modbus;
  int order = static_cast<int>(m.word_order);
  if (!(Bool(s, "enabled", &c->modbus_enabled) &&
        String(s, "listen_address", &m.listen_address, false) &&
        Int(s, "port", 0, 65535, &m.port) && Int(s, "max_clients", 1, 64, &m.max_clients) &&
        StringList(s, "allowed_clients", 0, 256, &m.allowed_clients) &&
        Enum(s, "word_order", kWordOrderNames, &order) && Int(s, "unit_id", 0, 255, &m.unit_id) &&
        Int(s, "idle_timeout_ms", 0, 86400000, &m.idle_timeout_ms)))
    return false;
  // Shorter than any PLC's poll: 1 ms dropped the PLC after its first reply.
  if (m.idle_timeout_ms > 0 && m.idle_timeout_ms < 1000)
    return FailAt(s.Get("idle_timeout_ms"), s.Key("idle_timeout_ms"),
                  std::to_string(m.idle_timeout_ms) +
                      " is out of range (0 = no idle timeout, or 1000..86400000: a PLC polling "
                      "less often than that is dropped)");
  m.word_order = static_cast<io::WordOrder>(order);
  return true;
}

bool Parser::Gpio(const Section& root, CellConfig* c) {
  Section& s = gpio_;
  if (!Table(root, "gpio", &s)) return false;
  if (!Keys(s, {"backend", "chip", "consumer", "trigger", "trigger_edge", "debounce_us", "pulse_ms",
                "ready", "busy", "pass", "reject", "fault"}))
    return false;
  io::GpioOptions& g = c->gpio;
  int backend = g.backend == "gpiod" ? 1 : 0;
  int edge = static_cast<int>(g.trigger_edge);
  if (!(Enum(s, "backend", kBackendNames, &backend) && String(s, "chip", &g.chip, false) &&
        String(s, "consumer", &g.consumer, false) && Line(s, "trigger", &g.trigger) &&
        Enum(s, "trigger_edge", kEdgeNames, &edge) &&
        Int(s, "debounce_us", 0, 1000000, &g.debounce_us) &&
        Int(s, "pulse_ms", 1, 10000, &g.pulse_ms)))
    return false;
  g.backend = std::string(kBackendNames.begin()[backend]);
  g.trigger_edge = static_cast<io::GpioEdge>(edge);
  for (int i = 0; i < static_cast<int>(io::GpioOutput::kCount); ++i) {
    if (!Line(s, kOutputNames.begin()[i], &g.outputs[i])) return false;
  }
  return true;
}

bool Parser::Cell(const Section& root, CellConfig* c) {
  Section s, x;
  if (!Table(root, "cell", &s) || !Keys(s, {"camera_to_cell"})) return false;
  if (!Table(s, "camera_to_cell", &x) || !Keys(x, {"R", "rpy_deg", "t"})) return false;
  bool has_r = false, has_rpy = false, has_t = false;
  double r[9];
  double rpy[3];
  double t[3];
  if (!NumberArray(x, "R", 9, -10, 10, r, &has_r)) return false;
  if (!NumberArray(x, "rpy_deg", 3, -360, 360, rpy, &has_rpy)) return false;
  if (!NumberArray(x, "t", 3, -100, 100, t, &has_t)) return false;
  if (has_r && has_rpy) {
    const bool rpy_later = LineOf(x.Get("rpy_deg")) >= LineOf(x.Get("R"));
    const char* key = rpy_later ? "rpy_deg" : "R";
    return FailAt(x.Get(key), x.Key(key), "give R or rpy_deg, not both");
  }
  if (has_r) {
    double dev = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double dot = 0;
        for (int k = 0; k < 3; ++k)
          dot += r[3 * i + k] * r[3 * j + k];
        dev = std::max(dev, std::abs(dot - (i == j ? 1.0 : 0.0)));
      }
    if (dev > kRotationTolerance)
      return FailAt(x.Get("R"), x.Key("R"),
                    "not a rotation (R*R^T differs from I by " + Short(dev) + ")");
    const double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) +
                       r[2] * (r[3] * r[7] - r[4] * r[6]);
    if (det < 0)
      return FailAt(x.Get("R"), x.Key("R"),
                    "not a rotation (determinant " + Short(det) + ", expected +1)");
    std::copy(r, r + 9, c->camera_to_cell_R.begin());
  }
  if (has_rpy) {
    const Eigen::Matrix3d R = RotationFromRpyDeg({rpy[0], rpy[1], rpy[2]});
    for (int i = 0; i < 9; ++i)
      c->camera_to_cell_R[static_cast<std::size_t>(i)] = R(i / 3, i % 3);
  }
  if (has_t) std::copy(t, t + 3, c->camera_to_cell_t.begin());
  return true;
}

bool Parser::Realtime(const Section& root, CellConfig* c) {
  Section s;
  if (!Table(root, "realtime", &s)) return false;
  if (!Keys(s, {"cpu_affinity", "sched_fifo_priority", "lock_memory"})) return false;
  const toml::array* a = nullptr;
  if (!Array(s, "cpu_affinity", &a)) return false;
  if (a) {
    const std::string name = s.Key("cpu_affinity");
    if (a->size() > 1024)
      return FailAt(a, name, std::to_string(a->size()) + " entries, expected 0..1024");
    std::vector<int> cpus;
    for (std::size_t i = 0; i < a->size(); ++i) {
      int cpu = 0;
      if (!IntNode(a->get(i), Elem(name, i), 0, 1023, &cpu)) return false;
      if (std::find(cpus.begin(), cpus.end(), cpu) != cpus.end())
        return FailAt(a->get(i), Elem(name, i), std::to_string(cpu) + " is listed twice");
      cpus.push_back(cpu);
    }
    c->realtime.cpu_affinity = std::move(cpus);
  }
  return Int(s, "sched_fifo_priority", 0, 99, &c->realtime.sched_fifo_priority) &&
         Bool(s, "lock_memory", &c->realtime.lock_memory);
}

bool Parser::Logging(const Section& root, CellConfig* c) {
  Section s;
  if (!Table(root, "logging", &s) || !Keys(s, {"level", "results"})) return false;
  int level = 2;
  for (int i = 0; i < static_cast<int>(kLevelNames.size()); ++i)
    if (kLevelNames.begin()[i] == c->log_level) level = i;
  if (!Enum(s, "level", kLevelNames, &level)) return false;
  c->log_level = std::string(kLevelNames.begin()[level]);
  return Bool(s, "results", &c->log_results);
}

bool Parser::Recording(const Section& root, CellConfig* c) {
  Section& s = recording_;
  if (!Table(root, "recording", &s) || !Keys(s, {"frames", "features", "max_frames", "select"}))
    return false;
  int select = static_cast<int>(c->record_select);
  if (!(String(s, "frames", &c->record_frames, true) &&
        String(s, "features", &c->record_features, true) &&
        Int(s, "max_frames", 0, kMaxInt, &c->record_max_frames) &&
        Enum(s, "select", kSelectNames, &select)))
    return false;
  c->record_select = static_cast<SaveSelect>(select);
  c->record_frames = ResolvePath(base_, c->record_frames);
  c->record_features = ResolvePath(base_, c->record_features);
  return true;
}

bool Parser::Overlay(const Section& root, CellConfig* c) {
  Section s;
  if (!Table(root, "overlay", &s) || !Keys(s, {"dir", "every", "select"})) return false;
  int select = static_cast<int>(c->overlay_select);
  if (!(String(s, "dir", &c->overlay_dir, true) && Int(s, "every", 1, 1000000, &c->overlay_every) &&
        Enum(s, "select", kSelectNames, &select)))
    return false;
  c->overlay_select = static_cast<SaveSelect>(select);
  c->overlay_dir = ResolvePath(base_, c->overlay_dir);
  return true;
}

bool Parser::CrossChecks(const Section& root, CellConfig* c) {
  // camera.trigger, when given, must be what trigger.mode implies.
  const int implied = c->trigger == TriggerSource::kFreeRun  ? 0
                      : c->trigger == TriggerSource::kCamera ? 2
                                                             : 1;
  if (camera_trigger_ >= 0 && camera_trigger_ != implied)
    return FailAt(camera_.Get("trigger"), camera_.Key("trigger"),
                  Quoted(kCameraTriggerNames.begin()[camera_trigger_]) +
                      " contradicts trigger.mode = " + Quoted(ToString(c->trigger)) +
                      " (which needs " + Quoted(kCameraTriggerNames.begin()[implied]) + ")");

  const toml::node* mode = trigger_.Get("mode");
  if (c->trigger == TriggerSource::kModbus && !c->modbus_enabled)
    return FailAt(mode, trigger_.Key("mode"), "\"modbus\" needs modbus.enabled = true");
  if (c->trigger == TriggerSource::kGpio) {
    if (c->gpio.backend != "gpiod")
      return FailAt(mode, trigger_.Key("mode"), "\"gpio\" needs gpio.backend = \"gpiod\"");
    if (!c->gpio.trigger.connected())
      return Fail(gpio_.line, gpio_.Key("trigger"), "required when trigger.mode = \"gpio\"");
  } else if (c->gpio.backend == "gpiod" && c->gpio.trigger.connected()) {
    // A wired part sensor that nothing reads: the cell ran in another mode without a word.
    return FailAt(gpio_.Get("trigger"), gpio_.Key("trigger"),
                  "a trigger line, but trigger.mode = " + Quoted(ToString(c->trigger)) +
                      " does not use it (set trigger.mode = \"gpio\", or remove gpio.trigger)");
  }
  // The cell reconnects a lost camera itself (camera.reconnect_initial_ms / reconnect_max_ms);
  // the GigE source's own backoff options in the URI were a second, competing schedule.
  if (camera::SourceUri u;
      camera::ParseSourceUri(c->camera.uri, &u, nullptr) == 0 && u.scheme == "gige")
    for (const char* key : {"reconnect_ms", "reconnect_max_ms"})
      if (u.option(key))
        return FailAt(camera_.Get("uri"), camera_.Key("uri"),
                      std::string("the URI option ") + key +
                          " is not for the cell: it reconnects by camera.reconnect_initial_ms "
                          "and camera.reconnect_max_ms");
  // A grab that waits less than the exposure, or in free run less than a frame period, times
  // out every time (camera_timeout on every cycle).
  if (c->camera.exposure_us > 0 && c->camera.exposure_us / 1000.0 >= c->camera.timeout_ms)
    return FailAt(
        camera_.Get("timeout_ms") ? camera_.Get("timeout_ms") : camera_.Get("exposure_us"),
        camera_.Key("timeout_ms"),
        std::to_string(c->camera.timeout_ms) + " ms is not longer than exposure_us (" +
            Num(c->camera.exposure_us / 1000.0) + " ms): every frame would time out");
  if (c->trigger == TriggerSource::kFreeRun && c->camera.frame_rate_hz > 0 &&
      1000.0 / c->camera.frame_rate_hz >= c->camera.timeout_ms)
    return FailAt(
        camera_.Get("timeout_ms") ? camera_.Get("timeout_ms") : camera_.Get("frame_rate_hz"),
        camera_.Key("timeout_ms"),
        std::to_string(c->camera.timeout_ms) + " ms is not longer than the frame period (" +
            Num(1000.0 / c->camera.frame_rate_hz) + " ms at frame_rate_hz = " +
            Num(c->camera.frame_rate_hz) + "): every free-run frame would time out");

  // Only the PLC's RESULT ACK (Modbus) clears a result: without Modbus, a cell that waits for it
  // would stop after its first result.
  if (!c->modbus_enabled && !c->overwrite_unacknowledged) {
    if (trigger_.Get("overwrite_unacknowledged"))
      return FailAt(trigger_.Get("overwrite_unacknowledged"),
                    trigger_.Key("overwrite_unacknowledged"),
                    "false needs modbus.enabled = true (only the PLC's RESULT ACK clears a "
                    "result; without Modbus set it to true)");
    // The key is not in the file: name the one that is (it named a key the file lacks).
    return FailAt(modbus_.Get("enabled"), modbus_.Key("enabled"),
                  "false needs trigger.overwrite_unacknowledged = true (its default, false, waits "
                  "for the PLC's RESULT ACK, which only Modbus carries)");
  }
  // What the cell writes must not be what it reads: opening a recording truncates its file, and
  // the replay source, the models and the calibration are memory-mapped or read from theirs (a
  // truncated mapping is a SIGBUS in the middle of a cycle); the config file is read again at a
  // reload, the images: camera's files at every frame. By file (a symbolic or hard link is the
  // same file) and by resolved path (the outputs need not exist yet); the features of several
  // jobs by the names the cell gives them (FeatureLogPath).
  const auto same_file = [](const std::string& a, const std::string& b) {
    return !a.empty() && !b.empty() &&
           (tools::SameFile(a, b) || tools::ResolvedPath(a) == tools::ResolvedPath(b));
  };
  std::vector<std::pair<std::string, std::string>> inputs;  // path, what it is
  camera::SourceUri source;
  std::string uri_error;
  const bool file_source = camera::ParseSourceUri(c->camera.uri, &source, &uri_error) == 0;
  for (const std::string& m : c->model_files)
    inputs.emplace_back(m, "a model file (model.files)");
  inputs.emplace_back(c->calibration_file, "the calibration file (calibration.file)");
  inputs.emplace_back(c->path, "this configuration file");
  struct Output {
    const char* key;
    std::string path;
    std::string named;  // as the messages quote it
  };
  std::vector<Output> outputs;
  if (!c->record_frames.empty())
    outputs.push_back({"frames", c->record_frames, Quoted(c->record_frames)});
  const std::size_t jobs = c->model_files.size();
  for (std::size_t k = 0; !c->record_features.empty() && k < jobs; ++k) {
    const std::string path = FeatureLogPath(c->record_features, k, jobs);
    outputs.push_back(
        {"features", path,
         jobs == 1 ? Quoted(path) : Quoted(path) + " (the log of job " + std::to_string(k) + ")"});
  }
  for (const Output& out : outputs) {
    for (const auto& [path, what] : inputs)
      if (same_file(out.path, path))
        return FailAt(
            recording_.Get(out.key), recording_.Key(out.key),
            out.named + " is " + what + "; writing it would truncate what the cell reads");
    if (const camera::SourceFileUse use =
            file_source ? camera::SourceReadsFile(source, out.path) : camera::SourceFileUse{})
      return FailAt(recording_.Get(out.key), recording_.Key(out.key),
                    out.named + (use.kind == camera::SourceFileUse::kAmongIts
                                     ? " lies among " + use.what +
                                           " (camera.uri): it would be read as a frame"
                                     : " is " + use.what +
                                           " (camera.uri); writing it would truncate what the "
                                           "cell reads"));
  }
  for (std::size_t k = 0; k < outputs.size(); ++k)
    for (std::size_t j = 0; j < k; ++j)
      if (same_file(outputs[k].path, outputs[j].path))
        return FailAt(
            recording_.Get(outputs[k].key), recording_.Key(outputs[k].key),
            outputs[k].named + " is also " +
                (std::string_view(outputs[j].key) == "frames" ? std::string("recording.frames")
                                                              : "the features log of another job"));

  // The drivers' own validation. Their messages start with the key ("modbus.port: ..."); the
  // line is that key's when the file has it, else the table's.
  c->modbus.job_count = static_cast<int>(c->model_files.size());
  std::string why;
  if (c->modbus_enabled && !c->modbus.IsValid(&why))
    return Fail(DriverLine(root, why, modbus_.line), "", why);
  why.clear();
  // With backend "none" the lines are ignored, as documented: they are not checked either.
  if (c->gpio.backend != "none" && !c->gpio.IsValid(&why))
    return Fail(DriverLine(root, why, gpio_.line), "", why);
  return true;
}

std::uint32_t Parser::DriverLine(const Section& root, const std::string& message,
                                 std::uint32_t fallback) {
  const auto colon = message.find(": ");
  if (colon == std::string::npos || colon == 0) return fallback;
  const toml::node* n = root.table->at_path(std::string_view(message).substr(0, colon)).node();
  const std::uint32_t line = LineOf(n);
  return line ? line : fallback;
}

}  // namespace

std::string FeatureLogPath(const std::string& path, std::size_t job, std::size_t jobs) {
  if (jobs == 1) return path;
  const std::filesystem::path p(path);
  return (p.parent_path() /
          (p.stem().string() + ".job" + std::to_string(job) + p.extension().string()))
      .string();
}

bool ParseCellConfig(const std::string& text, const std::string& name, const std::string& base_dir,
                     CellConfig* config, std::string* error) {
  std::string local_error;
  if (!error) error = &local_error;
  toml::table root;
#if TOML_EXCEPTIONS
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    *error = EscapeControl(name + ":" + std::to_string(e.source().begin.line) + ": " +
                           std::string(e.description()));
    return false;
  }
#else
  toml::parse_result parsed = toml::parse(text, name);
  if (!parsed) {
    const toml::parse_error& e = parsed.error();
    *error = EscapeControl(name + ":" + std::to_string(e.source().begin.line) + ": " +
                           std::string(e.description()));
    return false;
  }
  root = std::move(parsed).table();
#endif
  CellConfig c;
  c.path = name;
  Parser parser(name, base_dir, error);
  if (!parser.Parse(root, &c)) return false;
  *config = std::move(c);
  return true;
}

bool LoadCellConfig(const std::string& path, CellConfig* config, std::string* error) {
  std::string local_error;
  if (!error) error = &local_error;
  const std::string shown = path.empty() ? "''" : EscapeControl(path);  // one line
  if (path.empty()) {
    *error = "--config: an empty path (expected the TOML configuration file)";
    return false;
  }
  if (!tools::NotARegularFile(path).empty()) {
    // A FIFO's open would wait for a writer; a directory opens and reads as empty.
    *error = shown + ":0: not a regular file (expected the TOML configuration)";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *error = shown + ":0: cannot open the configuration file: " + std::strerror(errno);
    return false;
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) {
    *error = shown + ":0: cannot read the configuration file";
    return false;
  }
  // The directory with its symbolic links resolved: "../x" next to a config in a linked
  // directory means what the system makes of it (it was taken lexically, another directory).
  std::error_code ec;
  std::filesystem::path dir = std::filesystem::absolute(path, ec).parent_path();
  if (ec) dir = std::filesystem::path(path).parent_path();
  const std::filesystem::path real = std::filesystem::weakly_canonical(dir, ec);
  if (!ec) dir = real;
  return ParseCellConfig(text.str(), path, dir.lexically_normal().string(), config, error);
}

}  // namespace tribors::cell
