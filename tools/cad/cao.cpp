// ViSP .cao models (vpMbTracker::loadCAOModel's format):
//
//   V1                         version (V2: points carry two extra image coordinates)
//   load("part.cao", t=[0; 0; 0.1], tu=[0; 0; 90deg])   optional, before the points
//   N  then N lines "x y z"                              3D points
//   N  then N lines "i j [name=...]"                     3D lines (point indices)
//   N  then N lines "k l1 .. lk [name=...]"              faces from k lines
//   N  then N lines "k p1 .. pk [name=...]"              faces from k points
//   N  then N lines "p1 p2 radius"                       cylinders (optional; not polyhedral)
//   N  then N lines "radius centre p1 p2"                circles (optional; not polyhedral)
//
// `#` starts a comment anywhere; after the values a record needs, `key=value` attributes may
// follow, and any other word starts a free comment (ViSP ignores the rest of the line). Indices
// are local to each file; load()ed files are merged with index offsets, relative paths resolve
// against the including file, and recursion is bounded (depth, cycles).

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>
#include <tuple>

#include "core/geometry/pose.hpp"
#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools::cad {
namespace {

constexpr int kMaxLoadDepth = 16;

struct Statement {
  int line = 0;
  std::string_view text;  ///< without comment
  std::vector<std::string_view> tokens;
};

struct Attributes {
  std::string name;
};

class CaoParser {
 public:
  CaoParser(CaoModel* model, std::vector<std::string>* notes) : model_(model), notes_(notes) {}

  void Parse(const std::string& path, const Pose& parent_from_file, int depth);

 private:
  struct File {
    std::string path;
    std::string data;
    LineReader reader{std::string_view()};
    int total_lines = 0;
  };

  bool NextStatement(File& f, Statement* st) {
    std::string_view line;
    while (f.reader.Next(&line)) {
      const std::size_t hash = line.find('#');
      if (hash != std::string_view::npos) line = line.substr(0, hash);
      SplitTokens(line, &st->tokens);
      if (st->tokens.empty()) continue;
      st->line = f.reader.line();
      st->text = line;
      return true;
    }
    return false;
  }

  [[noreturn]] void Fail(const File& f, int line, const std::string& message) {
    throw InputError(Where(f.path, line, message));
  }

  void Note(const File& f, int line, const std::string& message) {
    if (notes_) notes_->push_back(Where(f.path, line, message));
  }

  /// Reads the next statement as a section count.
  std::int64_t Count(File& f, const char* what, Statement* st) {
    if (!NextStatement(f, st)) {
      Fail(f, f.reader.line(),
           std::string("unexpected end of file, expected the number of ") + what);
    }
    return CountOf(f, what, *st);
  }

  std::int64_t CountOf(const File& f, const char* what, const Statement& st) {
    std::int64_t n = 0;
    if (!ParseInt(st.tokens[0], &n) || n < 0) {
      Fail(f, st.line, "bad count " + Quote(st.tokens[0]) + ", expected the number of " + what);
    }
    double extra = 0;
    if (st.tokens.size() > 1 && ParseDouble(st.tokens[1], &extra)) {
      Fail(f, st.line,
           std::string("expected one number (the number of ") + what + "), found a record of " +
               std::to_string(st.tokens.size()) +
               " values; does the count of the section above match?");
    }
    if (n > f.total_lines) {
      Fail(f, st.line,
           "count of " + std::string(what) + " " + std::to_string(n) + " exceeds the " +
               std::to_string(f.total_lines) + " lines of the file");
    }
    return n;
  }

  /// The next record of `what` with at least `need` tokens.
  void Record(File& f, const char* what, std::size_t need, Statement* st) {
    if (!NextStatement(f, st)) {
      Fail(f, f.reader.line(),
           std::string("unexpected end of file, expected more ") + what +
               " (the count above is larger than the records that follow)");
    }
    if (st->tokens.size() < need) {
      Fail(f, st->line,
           std::string("expected ") + std::to_string(need) + " values for " + what + ", found " +
               std::to_string(st->tokens.size()) + " (is the count of " + what + " too large?)");
    }
  }

  double Number(const File& f, const Statement& st, std::size_t i, const char* what) {
    double v = 0;
    if (!ParseDouble(st.tokens[i], &v)) {
      Fail(f, st.line, "bad number " + Quote(st.tokens[i]) + " (expected " + what + ")");
    }
    return v;
  }

  std::uint32_t Index(const File& f, const Statement& st, std::size_t i, std::int64_t limit,
                      const char* what) {
    std::int64_t v = 0;
    if (!ParseInt(st.tokens[i], &v)) {
      Fail(f, st.line, "bad index " + Quote(st.tokens[i]) + " (expected " + what + ")");
    }
    if (v < 0 || v >= limit) {
      Fail(f, st.line,
           std::string(what) + " " + std::to_string(v) + " out of range (" + std::to_string(limit) +
               " defined in this file)");
    }
    return static_cast<std::uint32_t>(v);
  }

  /// Tokens after the values a record needs: key=value attributes, then an optional comment.
  Attributes Trailing(const File& f, const Statement& st, std::size_t from) {
    Attributes a;
    for (std::size_t i = from; i < st.tokens.size(); ++i) {
      const std::string_view t = st.tokens[i];
      const std::size_t eq = t.find('=');
      if (eq == std::string_view::npos || eq == 0) {
        double v = 0;
        if (ParseDouble(t, &v)) {
          Fail(f, st.line,
               "unexpected extra value " + Quote(t) + " (expected " + std::to_string(from) +
                   " values, then key=value attributes or a comment)");
        }
        break;  // free comment
      }
      const std::string key(t.substr(0, eq));
      if (key == "name") a.name = std::string(t.substr(eq + 1));
    }
    return a;
  }

  void Load(File& f, const Statement& st, const Pose& parent_from_file, int depth);

  CaoModel* model_;
  std::vector<std::string>* notes_;
  std::vector<std::string> stack_;  // canonical paths being loaded
};

std::string Canonical(const std::string& path) {
  std::error_code ec;
  auto p = std::filesystem::weakly_canonical(path, ec);
  return ec ? std::filesystem::absolute(path).lexically_normal().string() : p.string();
}

/// Three numbers separated by ';', ',' or blanks, each optionally suffixed `deg` or `rad`.
bool ParseTriple(std::string_view s, bool angles, Eigen::Vector3d* out) {
  std::vector<std::string_view> parts;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ';' || s[i] == ',' || s[i] == ' ' || s[i] == '\t'))
      ++i;
    std::size_t j = i;
    while (j < s.size() && !(s[j] == ';' || s[j] == ',' || s[j] == ' ' || s[j] == '\t'))
      ++j;
    if (j > i) parts.push_back(s.substr(i, j - i));
    i = j;
  }
  if (parts.size() != 3) return false;
  for (int k = 0; k < 3; ++k) {
    std::string_view p = parts[static_cast<std::size_t>(k)];
    double factor = 1.0;
    if (angles && p.size() > 3 && p.substr(p.size() - 3) == "deg") {
      p.remove_suffix(3);
      factor = std::numbers::pi / 180.0;
    } else if (angles && p.size() > 3 && p.substr(p.size() - 3) == "rad") {
      p.remove_suffix(3);
    }
    double v = 0;
    if (!ParseDouble(p, &v)) return false;
    (*out)[k] = v * factor;
  }
  return true;
}

void CaoParser::Load(File& f, const Statement& st, const Pose& parent_from_file, int depth) {
  const std::string_view text = st.text;
  const std::size_t open = text.find('(');
  const std::size_t q0 = text.find('"', open);
  const std::size_t q1 = q0 == std::string_view::npos ? q0 : text.find('"', q0 + 1);
  const std::size_t close = text.rfind(')');
  if (open == std::string_view::npos || q1 == std::string_view::npos ||
      close == std::string_view::npos || close < q1) {
    Fail(f, st.line,
         "malformed load(), expected load(\"relative/path.cao\" [, t=[x; y; z]] "
         "[, tu=[rx; ry; rz]])");
  }
  const std::string sub(text.substr(q0 + 1, q1 - q0 - 1));
  if (sub.empty()) Fail(f, st.line, "load() with an empty file name");
  const std::string_view params = text.substr(q1 + 1, close - q1 - 1);
  Eigen::Vector3d t = Eigen::Vector3d::Zero(), tu = Eigen::Vector3d::Zero();
  for (const auto& [key, angles, target] :
       {std::tuple<const char*, bool, Eigen::Vector3d*>{"tu=[", true, &tu},
        std::tuple<const char*, bool, Eigen::Vector3d*>{"t=[", false, &t}}) {
    std::size_t k = params.find(key);
    // "t=[" must not match inside "tu=[" (it cannot: 'u' precedes '='), nor inside a longer key.
    while (k != std::string_view::npos && k > 0 &&
           std::isalnum(static_cast<unsigned char>(params[k - 1]))) {
      k = params.find(key, k + 1);
    }
    if (k == std::string_view::npos) continue;
    const std::size_t start = k + std::strlen(key);
    const std::size_t end = params.find(']', start);
    if (end == std::string_view::npos ||
        !ParseTriple(params.substr(start, end - start), angles, target)) {
      Fail(f, st.line,
           std::string("load(): bad ") + key + "...], expected three numbers" +
               (angles ? " (radians, or suffixed deg)" : ""));
    }
    // 1e300 as an angle made every vertex of the loaded file NaN, blamed on that file's lines.
    if (!(target->cwiseAbs().maxCoeff() <= (angles ? 1e3 : 1e6)))
      Fail(f, st.line,
           std::string("load(): ") + key + "...] beyond " + (angles ? "1e3 radians" : "1e6 m"));
  }
  std::filesystem::path sub_path(sub);
  if (sub_path.is_relative()) sub_path = std::filesystem::path(f.path).parent_path() / sub_path;
  const std::string resolved = sub_path.lexically_normal().string();
  const std::string canonical = Canonical(resolved);
  if (std::find(stack_.begin(), stack_.end(), canonical) != stack_.end()) {
    std::string chain;
    for (const auto& s : stack_)
      chain += std::filesystem::path(s).filename().string() + " -> ";
    chain += std::filesystem::path(canonical).filename().string();
    Fail(f, st.line, "load() cycle: " + Quote(sub) + " is already being loaded (" + chain + ")");
  }
  if (depth + 1 > kMaxLoadDepth) {
    Fail(f, st.line, "load() nested deeper than " + std::to_string(kMaxLoadDepth) + " files");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(resolved, ec)) {
    Fail(f, st.line, "load(): cannot open " + Quote(sub) + " (resolved to " + resolved + ")");
  }
  Parse(resolved, parent_from_file * Pose::FromRvecT(tu, t), depth + 1);
}

void CaoParser::Parse(const std::string& path, const Pose& parent_from_file, int depth) {
  File f;
  f.path = path;
  f.data = ReadFile(path);
  f.reader = LineReader(f.data);
  f.total_lines = static_cast<int>(std::count(f.data.begin(), f.data.end(), '\n')) + 1;
  stack_.push_back(Canonical(path));
  Wireframe& w = model_->wireframe;

  Statement st;
  if (!NextStatement(f, &st)) Fail(f, 1, "empty file, expected the .cao header V1");
  int version = 0;
  {
    const std::string_view v = st.tokens[0];
    std::int64_t n = 0;
    if (v.size() < 2 || (v[0] != 'V' && v[0] != 'v') || !ParseInt(v.substr(1), &n) ||
        (n != 1 && n != 2)) {
      Fail(f, st.line, "bad header " + Quote(v) + ", expected the .cao version V1 (or V2)");
    }
    version = static_cast<int>(n);
  }

  // Header: load() lines, then the number of points.
  for (;;) {
    if (!NextStatement(f, &st)) {
      Fail(f, f.reader.line(), "unexpected end of file, expected the number of points");
    }
    const std::string head = Lower(st.tokens[0].substr(0, 4));
    if (head != "load") break;
    Load(f, st, parent_from_file, depth);
  }

  // Points.
  const std::int64_t num_points = CountOf(f, "points", st);
  const auto offset = static_cast<std::uint32_t>(w.vertices.size());
  const std::size_t point_values = version == 2 ? 5 : 3;
  for (std::int64_t k = 0; k < num_points; ++k) {
    Record(f, "points", point_values, &st);
    Eigen::Vector3d p;
    for (int c = 0; c < 3; ++c)
      p[c] = Number(f, st, static_cast<std::size_t>(c), "x y z");
    for (std::size_t c = 3; c < point_values; ++c)
      Number(f, st, c, "x y z u v");
    Trailing(f, st, point_values);
    w.vertices.push_back(parent_from_file.apply(p));
    model_->vertex_origin.push_back({path, st.line});
  }

  // 3D lines.
  const std::int64_t num_lines = Count(f, "lines", &st);
  std::vector<std::array<std::uint32_t, 2>> lines;
  for (std::int64_t k = 0; k < num_lines; ++k) {
    Record(f, "lines", 2, &st);
    const std::uint32_t a = Index(f, st, 0, num_points, "point index");
    const std::uint32_t b = Index(f, st, 1, num_points, "point index");
    if (a == b) Fail(f, st.line, "line from point " + std::to_string(a) + " to itself");
    const Attributes attr = Trailing(f, st, 2);
    lines.push_back({a, b});
    w.edges.push_back({a + offset, b + offset, kNoFace, kNoFace, 0, attr.name});
    model_->edge_origin.push_back({path, st.line});
  }

  // Faces from lines: chain the lines into a closed loop.
  const std::int64_t num_line_faces = Count(f, "faces from lines", &st);
  for (std::int64_t k = 0; k < num_line_faces; ++k) {
    Record(f, "faces from lines", 1, &st);
    std::int64_t n = 0;
    if (!ParseInt(st.tokens[0], &n) || n < 3) {
      Fail(f, st.line, "bad line count " + Quote(st.tokens[0]) + ", a face needs at least 3 lines");
    }
    if (st.tokens.size() < static_cast<std::size_t>(n) + 1) {
      Fail(f, st.line,
           "face announces " + std::to_string(n) + " lines but lists " +
               std::to_string(st.tokens.size() - 1));
    }
    std::vector<std::array<std::uint32_t, 2>> sides;
    for (std::int64_t i = 0; i < n; ++i) {
      sides.push_back(
          lines[Index(f, st, static_cast<std::size_t>(i) + 1, num_lines, "line index")]);
    }
    const Attributes attr = Trailing(f, st, static_cast<std::size_t>(n) + 1);
    std::vector<bool> used(sides.size(), false);
    std::vector<std::uint32_t> loop = {sides[0][0], sides[0][1]};
    used[0] = true;
    for (std::size_t step = 1; step < sides.size(); ++step) {
      const std::uint32_t end = loop.back();
      std::size_t next = sides.size();
      for (std::size_t i = 0; i < sides.size() && next == sides.size(); ++i) {
        if (!used[i] && (sides[i][0] == end || sides[i][1] == end)) next = i;
      }
      if (next == sides.size()) {
        Fail(f, st.line,
             "the lines of this face do not form a closed loop (nothing continues "
             "at point " +
                 std::to_string(end) + ")");
      }
      used[next] = true;
      loop.push_back(sides[next][0] == end ? sides[next][1] : sides[next][0]);
    }
    if (loop.back() != loop.front()) {
      Fail(f, st.line,
           "the lines of this face do not form a closed loop (it ends at point " +
               std::to_string(loop.back()) + ", not at " + std::to_string(loop.front()) + ")");
    }
    loop.pop_back();
    for (auto& v : loop)
      v += offset;
    w.faces.push_back({loop, attr.name, {}});
    model_->face_origin.push_back({path, st.line});
  }

  // Faces from points.
  const std::int64_t num_point_faces = Count(f, "faces from points", &st);
  for (std::int64_t k = 0; k < num_point_faces; ++k) {
    Record(f, "faces from points", 1, &st);
    std::int64_t n = 0;
    if (!ParseInt(st.tokens[0], &n) || n < 3) {
      Fail(f, st.line,
           "bad point count " + Quote(st.tokens[0]) + ", a face needs at least 3 points");
    }
    if (st.tokens.size() < static_cast<std::size_t>(n) + 1) {
      Fail(f, st.line,
           "face announces " + std::to_string(n) + " points but lists " +
               std::to_string(st.tokens.size() - 1));
    }
    std::vector<std::uint32_t> loop;
    for (std::int64_t i = 0; i < n; ++i) {
      loop.push_back(Index(f, st, static_cast<std::size_t>(i) + 1, num_points, "point index") +
                     offset);
    }
    const Attributes attr = Trailing(f, st, static_cast<std::size_t>(n) + 1);
    w.faces.push_back({loop, attr.name, {}});
    model_->face_origin.push_back({path, st.line});
  }

  // Cylinders and circles (optional in old files): validated, then ignored.
  if (NextStatement(f, &st)) {
    const int count_line = st.line;
    const std::int64_t num_cylinders = CountOf(f, "cylinders", st);
    for (std::int64_t k = 0; k < num_cylinders; ++k) {
      Record(f, "cylinders", 3, &st);
      Index(f, st, 0, num_points, "point index");
      Index(f, st, 1, num_points, "point index");
      Number(f, st, 2, "radius");
      Trailing(f, st, 3);
    }
    if (num_cylinders > 0) {
      Note(f, count_line,
           std::to_string(num_cylinders) + " cylinder(s) ignored (only polyhedral edges are used)");
    }
    if (NextStatement(f, &st)) {
      const int circle_line = st.line;
      const std::int64_t num_circles = CountOf(f, "circles", st);
      for (std::int64_t k = 0; k < num_circles; ++k) {
        Record(f, "circles", 4, &st);
        Number(f, st, 0, "radius");
        for (std::size_t i = 1; i < 4; ++i)
          Index(f, st, i, num_points, "point index");
        Trailing(f, st, 4);
      }
      if (num_circles > 0) {
        Note(f, circle_line,
             std::to_string(num_circles) + " circle(s) ignored (only polyhedral edges are used)");
      }
      if (NextStatement(f, &st)) {
        Fail(f, st.line,
             "unexpected content after the circles section; does a count above "
             "match its records?");
      }
    }
  }
  stack_.pop_back();
}

}  // namespace

CaoModel ReadCao(const std::string& path, std::vector<std::string>* notes) {
  CaoModel model;
  CaoParser parser(&model, notes);
  parser.Parse(path, Pose{}, 0);
  Wireframe& w = model.wireframe;

  // Merge points with identical coordinates (parts written separately often share corners),
  // and drop points that no line or face uses (e.g. cylinder axes).
  const std::size_t n = w.vertices.size();
  std::map<std::array<double, 3>, std::uint32_t> first;
  std::vector<std::uint32_t> remap(n);
  std::size_t merged = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& v = w.vertices[i];
    const auto [it, inserted] =
        first.emplace(std::array<double, 3>{v.x(), v.y(), v.z()}, static_cast<std::uint32_t>(i));
    remap[i] = it->second;
    if (!inserted) ++merged;
  }
  std::vector<bool> used(n, false);
  for (auto& e : w.edges) {
    e.a = remap[e.a];
    e.b = remap[e.b];
    used[e.a] = used[e.b] = true;
  }
  for (auto& face : w.faces) {
    for (auto& v : face.vertices) {
      v = remap[v];
      used[v] = true;
    }
  }
  std::vector<std::uint32_t> compact(n, 0);
  std::vector<Eigen::Vector3d> vertices;
  std::vector<CaoOrigin> origins;
  std::size_t dropped = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!used[i]) {
      if (remap[i] == i) ++dropped;
      continue;
    }
    compact[i] = static_cast<std::uint32_t>(vertices.size());
    vertices.push_back(w.vertices[i]);
    origins.push_back(model.vertex_origin[i]);
  }
  for (auto& e : w.edges) {
    e.a = compact[e.a];
    e.b = compact[e.b];
  }
  for (auto& face : w.faces) {
    for (auto& v : face.vertices)
      v = compact[v];
  }
  w.vertices = std::move(vertices);
  model.vertex_origin = std::move(origins);
  if (notes && merged > 0) {
    notes->push_back(Where(path, 0,
                           std::to_string(merged) + " point(s) with the coordinates of "
                                                    "an earlier point merged into it"));
  }
  if (notes && dropped > 0) {
    notes->push_back(
        Where(path, 0, std::to_string(dropped) + " point(s) used by no line or face dropped"));
  }
  if (w.edges.empty() && w.faces.empty()) {
    throw InputError(Where(path, 0, "the model has no lines and no faces"));
  }
  return model;
}

}  // namespace tribors::tools::cad
