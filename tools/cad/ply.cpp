// PLY (ascii, binary_little_endian, binary_big_endian): the `vertex` element's x, y, z and the
// `face` element's vertex index list (`vertex_indices` or `vertex_index`); every other element
// and property is read past. Element counts are checked against the bytes left in the file
// before anything is allocated from them.

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools::cad {
namespace {

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(std::string_view s, Type* t) {
  struct Name {
    const char* a;
    const char* b;
    Type t;
  };
  static constexpr Name kNames[] = {
      {"char", "int8", Type::kInt8},        {"uchar", "uint8", Type::kUint8},
      {"short", "int16", Type::kInt16},     {"ushort", "uint16", Type::kUint16},
      {"int", "int32", Type::kInt32},       {"uint", "uint32", Type::kUint32},
      {"float", "float32", Type::kFloat32}, {"double", "float64", Type::kFloat64}};
  for (const auto& n : kNames) {
    if (s == n.a || s == n.b) {
      *t = n.t;
      return true;
    }
  }
  return false;
}

std::size_t Size(Type t) {
  switch (t) {
    case Type::kInt8:
    case Type::kUint8:
      return 1;
    case Type::kInt16:
    case Type::kUint16:
      return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 1;
}

bool IsInteger(Type t) {
  return t != Type::kFloat32 && t != Type::kFloat64;
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool list = false;
  Type count_type = Type::kUint8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  int line = 0;
  std::vector<Property> properties;
};

enum class Format { kAscii, kLittle, kBig };

class PlyReader {
 public:
  PlyReader(const std::string& path, const std::string& data) : path_(path), data_(data) {}

  TriangleMesh Read(std::vector<std::string>* notes);

 private:
  [[noreturn]] void FailLine(int line, const std::string& message) {
    throw InputError(Where(path_, line, message));
  }
  [[noreturn]] void FailByte(std::size_t offset, const std::string& message) {
    throw InputError(Where(path_, 0, "byte " + std::to_string(offset) + ": " + message));
  }

  void ReadHeader();
  /// One scalar from the data section; `what` names it for messages.
  double Value(Type type, const char* what);
  double Binary(Type type, const char* what);

  const std::string& path_;
  const std::string& data_;
  Format format_ = Format::kAscii;
  std::vector<Element> elements_;
  std::size_t body_ = 0;  // first byte after end_header
  int body_line_ = 0;     // line number of the first data line (ascii)
  // Data cursor.
  std::size_t pos_ = 0;
  TokenStream* tokens_ = nullptr;
};

void PlyReader::ReadHeader() {
  LineReader reader(data_);
  std::string_view line;
  std::vector<std::string_view> tok;
  if (!reader.Next(&line) || line != "ply") FailLine(1, "expected the PLY magic line 'ply'");
  bool have_format = false;
  for (;;) {
    if (!reader.Next(&line))
      FailLine(reader.line(), "unexpected end of file in the header, expected 'end_header'");
    SplitTokens(line, &tok);
    if (tok.empty()) continue;
    const int ln = reader.line();
    if (tok[0] == "end_header") {
      body_ = reader.position();
      body_line_ = ln + 1;
      break;
    }
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() != 3)
        FailLine(ln, "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (tok[1] == "ascii") {
        format_ = Format::kAscii;
      } else if (tok[1] == "binary_little_endian") {
        format_ = Format::kLittle;
      } else if (tok[1] == "binary_big_endian") {
        format_ = Format::kBig;
      } else {
        FailLine(ln, "unknown PLY format " + Quote(tok[1]) +
                         " (expected ascii, binary_little_endian or binary_big_endian)");
      }
      if (tok[2] != "1.0")
        FailLine(ln, "unsupported PLY version " + Quote(tok[2]) + " (expected 1.0)");
      have_format = true;
    } else if (tok[0] == "element") {
      std::int64_t n = 0;
      if (tok.size() != 3 || !ParseInt(tok[2], &n) || n < 0) {
        FailLine(ln, "expected 'element <name> <count>' with a count >= 0");
      }
      elements_.push_back({std::string(tok[1]), static_cast<std::uint64_t>(n), ln, {}});
    } else if (tok[0] == "property") {
      if (elements_.empty()) FailLine(ln, "property before any element");
      Property p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.list = true;
        if (!ParseType(tok[2], &p.count_type) || !IsInteger(p.count_type)) {
          FailLine(ln, "bad list count type " + Quote(tok[2]) + " (expected an integer type)");
        }
        if (!ParseType(tok[3], &p.type)) FailLine(ln, "unknown property type " + Quote(tok[3]));
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        if (!ParseType(tok[1], &p.type)) FailLine(ln, "unknown property type " + Quote(tok[1]));
        p.name = std::string(tok[2]);
      } else {
        FailLine(ln,
                 "expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      elements_.back().properties.push_back(p);
    } else {
      FailLine(ln, "unexpected header line starting with " + Quote(tok[0]));
    }
  }
  if (!have_format) FailLine(1, "PLY header without a 'format' line");
  // Counts against the file size: every instance needs at least its fixed-size part (binary)
  // or one character and a separator per property (ascii).
  std::uint64_t need = 0;
  const std::uint64_t left = data_.size() - body_;
  for (const auto& e : elements_) {
    std::uint64_t min_bytes = 0;
    for (const auto& p : e.properties) {
      min_bytes += format_ == Format::kAscii ? 2 : Size(p.list ? p.count_type : p.type);
    }
    if (min_bytes == 0) continue;
    if (e.count > left / min_bytes || need + e.count * min_bytes > left) {
      FailLine(e.line, "element '" + e.name + "' announces " + std::to_string(e.count) +
                           " entries, more than the " + std::to_string(left) +
                           " bytes after the header can hold");
    }
    need += e.count * min_bytes;
  }
}

double PlyReader::Binary(Type type, const char* what) {
  const std::size_t n = Size(type);
  if (data_.size() - pos_ < n) {
    FailByte(pos_, std::string("truncated binary PLY, expected ") + what);
  }
  unsigned char b[8];
  std::memcpy(b, data_.data() + pos_, n);
  pos_ += n;
  const bool swap = (format_ == Format::kBig) != (std::endian::native == std::endian::big);
  if (swap) std::reverse(b, b + n);
  switch (type) {
    case Type::kInt8:
      return static_cast<double>(static_cast<std::int8_t>(b[0]));
    case Type::kUint8:
      return static_cast<double>(b[0]);
    case Type::kInt16: {
      std::int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case Type::kUint16: {
      std::uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case Type::kInt32: {
      std::int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Type::kUint32: {
      std::uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Type::kFloat32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Type::kFloat64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0;
}

double PlyReader::Value(Type type, const char* what) {
  if (format_ != Format::kAscii) {
    const std::size_t at = pos_;
    const double v = Binary(type, what);
    if (!std::isfinite(v)) FailByte(at, std::string("non-finite ") + what);
    return v;
  }
  std::string_view tok;
  if (!tokens_->Next(&tok)) {
    FailLine(tokens_->line(), std::string("unexpected end of file, expected ") + what);
  }
  double v = 0;
  if (IsInteger(type)) {
    std::int64_t i = 0;
    if (!ParseInt(tok, &i))
      FailLine(tokens_->line(), "bad integer " + Quote(tok) + " (expected " + what + ")");
    v = static_cast<double>(i);
  } else if (!ParseDouble(tok, &v)) {
    FailLine(tokens_->line(), "bad number " + Quote(tok) + " (expected a finite " + what + ")");
  }
  return v;
}

TriangleMesh PlyReader::Read(std::vector<std::string>* notes) {
  ReadHeader();
  TriangleMesh mesh;
  struct Face {
    std::vector<std::uint32_t> loop;
    int line;
    std::size_t offset;
  };
  std::vector<Face> faces;
  std::uint64_t vertex_count = 0;
  bool have_vertices = false, have_faces = false;
  TokenStream tokens(std::string_view(data_).substr(body_), body_line_);
  tokens_ = &tokens;
  pos_ = body_;
  std::vector<std::uint32_t> loop;
  for (const Element& e : elements_) {
    // A second vertex or face element was skipped as an unknown one: its part went missing.
    if ((e.name == "vertex" && have_vertices) || (e.name == "face" && have_faces))
      FailLine(e.line, "a second element '" + e.name + "' (expected one)");
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int xyz[3] = {-1, -1, -1};
    int index_list = -1;
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      const Property& p = e.properties[i];
      if (is_vertex && !p.list) {
        if (p.name == "x") xyz[0] = static_cast<int>(i);
        if (p.name == "y") xyz[1] = static_cast<int>(i);
        if (p.name == "z") xyz[2] = static_cast<int>(i);
      }
      if (is_face && p.list && index_list < 0 &&
          (p.name == "vertex_indices" || p.name == "vertex_index")) {
        index_list = static_cast<int>(i);
      }
    }
    if (is_vertex) {
      if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) {
        FailLine(e.line, "element 'vertex' without scalar properties x, y and z");
      }
      have_vertices = true;
      vertex_count = e.count;
      mesh.vertices.reserve(e.count);
    }
    if (is_face) {
      if (index_list < 0) {
        FailLine(e.line, "element 'face' without a 'vertex_indices' list property");
      }
      have_faces = true;
    }
    // An element without properties holds no bytes, whatever its count (found by fuzzing: a
    // count of 11,111,111,111 made this loop spin for minutes).
    if (e.properties.empty()) continue;
    for (std::uint64_t k = 0; k < e.count; ++k) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      const std::size_t offset = pos_;
      for (std::size_t i = 0; i < e.properties.size(); ++i) {
        const Property& p = e.properties[i];
        if (!p.list) {
          const double x = Value(p.type, "a property value");
          for (int c = 0; c < 3; ++c) {
            if (is_vertex && xyz[c] == static_cast<int>(i)) v[c] = x;
          }
          continue;
        }
        const std::size_t count_at = pos_;
        const double n = Value(p.count_type, "a list length");
        if (format_ == Format::kAscii) {
          if (n < 0 || n > static_cast<double>(data_.size() / 2 + 1)) {
            FailLine(tokens.line(), "list length " + std::to_string(static_cast<long long>(n)) +
                                        " is negative or exceeds what the file can hold");
          }
        } else {
          const double bytes = n * static_cast<double>(Size(p.type));
          if (n < 0 || bytes > static_cast<double>(data_.size() - pos_)) {
            FailByte(count_at, "truncated binary PLY: a list of " +
                                   std::to_string(static_cast<long long>(n)) + " items needs " +
                                   std::to_string(static_cast<long long>(bytes)) + " bytes, " +
                                   std::to_string(data_.size() - pos_) + " are left");
          }
        }
        const bool indices = is_face && index_list == static_cast<int>(i);
        if (indices) loop.clear();
        for (std::int64_t j = 0; j < static_cast<std::int64_t>(n); ++j) {
          const double x = Value(p.type, "a list item");
          if (!indices) continue;
          if (x < 0 || x != std::floor(x) || x > std::numeric_limits<std::uint32_t>::max()) {
            if (format_ == Format::kAscii) {
              FailLine(tokens.line(), "bad vertex index " + std::to_string(x));
            }
            FailByte(pos_, "bad vertex index " + std::to_string(x));
          }
          loop.push_back(static_cast<std::uint32_t>(x));
        }
        if (indices) {
          if (loop.size() < 3) {
            if (format_ == Format::kAscii) {
              FailLine(tokens.line(), "face with " + std::to_string(loop.size()) +
                                          " vertices, expected at least 3");
            }
            FailByte(offset, "face " + std::to_string(k) + " has " + std::to_string(loop.size()) +
                                 " vertices, expected at least 3");
          }
          faces.push_back({loop, tokens.line(), offset});
        }
      }
      if (is_vertex) mesh.vertices.push_back(v);
    }
  }
  if (!have_vertices) FailLine(1, "PLY without a 'vertex' element");
  if (!have_faces) FailLine(1, "PLY without a 'face' element (point clouds are not CAD models)");
  if (format_ == Format::kAscii) {
    std::string_view tok;
    if (tokens.Next(&tok)) {
      FailLine(tokens.line(), "unexpected data " + Quote(tok) + " after the last element");
    }
  } else if (pos_ != data_.size()) {
    // Bytes after the last element: a header that announces fewer elements than the file holds
    // (those faces were dropped without a word), or a damaged file.
    FailByte(pos_, std::to_string(data_.size() - pos_) +
                       " bytes after the last element (the header announces fewer elements than "
                       "the file holds?)");
  }
  std::size_t degenerate = 0;
  for (const Face& f : faces) {
    for (const auto i : f.loop) {
      if (i >= vertex_count) {
        const std::string message = "vertex index " + std::to_string(i) + " out of range (" +
                                    std::to_string(vertex_count) + " vertices)";
        if (format_ == Format::kAscii) FailLine(f.line, message);
        FailByte(f.offset, message);
      }
    }
    if (!AddPolygon(&mesh, f.loop)) ++degenerate;
  }
  if (degenerate > 0 && notes) {
    notes->push_back(Where(path_, 0, std::to_string(degenerate) + " face(s) without area dropped"));
  }
  if (mesh.triangles.empty()) throw InputError(Where(path_, 0, "PLY with no faces"));
  return mesh;
}

}  // namespace

TriangleMesh ReadPly(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes) {
  return PlyReader(path, data).Read(notes);
}

}  // namespace tribors::tools::cad
