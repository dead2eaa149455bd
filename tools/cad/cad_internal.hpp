#pragma once
/// Shared pieces of the CAD importers (tools/cad only): file reading, tokenizing with line
/// numbers, strict number parsing, and the triangle mesh -> wireframe derivation.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/wireframe/wireframe.hpp"
#include "tools/cad/load_cad.hpp"

namespace tribors::tools::cad {

/// Largest CAD file read [bytes].
constexpr std::uint64_t kMaxFileBytes = 2ull << 30;

/// Whole file contents; InputError when it cannot be read or exceeds kMaxFileBytes.
std::string ReadFile(const std::string& path);

/// Splits `text` into lines (LF or CRLF), numbered from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  /// Next line without its terminator; false at the end.
  bool Next(std::string_view* line);
  [[nodiscard]] int line() const { return line_; }
  /// Bytes not yet consumed.
  [[nodiscard]] std::size_t remaining() const { return text_.size() - pos_; }
  [[nodiscard]] std::size_t position() const { return pos_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

/// Whitespace-separated tokens of a text, with the line of each.
class TokenStream {
 public:
  explicit TokenStream(std::string_view text, int first_line = 1)
      : text_(text), line_(first_line) {}
  /// Next token; false at the end.
  bool Next(std::string_view* token);
  /// Line of the last token returned (or of the end, after the last one).
  [[nodiscard]] int line() const { return token_line_ ? token_line_ : line_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 0;
};

/// Whitespace-separated tokens of `line` (appended to `out` after clearing it).
void SplitTokens(std::string_view line, std::vector<std::string_view>* out);

/// Strict parsers: the whole token must be the number; doubles must be finite.
bool ParseDouble(std::string_view token, double* value);
bool ParseInt(std::string_view token, std::int64_t* value);

/// `'text'` for messages, shortened when long.
std::string Quote(std::string_view token);

/// ASCII lower case.
std::string Lower(std::string_view s);

/// A triangle soup as read from a mesh file, in file units.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// Appends polygon `loop` (vertex indices into mesh.vertices, 3 or more) as triangles, ear
/// clipping non-convex polygons. Returns false when the polygon has no area.
bool AddPolygon(TriangleMesh* mesh, const std::vector<std::uint32_t>& loop);

/// Format readers (file units, no scaling). `data` is the whole file.
TriangleMesh ReadStl(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes);
TriangleMesh ReadObj(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes);
TriangleMesh ReadPly(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes);

/// Where a .cao element came from, to turn Finalize() messages into `file:line:` ones.
struct CaoOrigin {
  std::string file;
  int line = 0;
};
struct CaoModel {
  Wireframe wireframe;  ///< not finalized
  std::vector<CaoOrigin> vertex_origin, edge_origin, face_origin;
};
/// Reads a .cao file and, recursively, the files it load()s.
CaoModel ReadCao(const std::string& path, std::vector<std::string>* notes);

/// Welds, merges coplanar triangles into faces, selects edges by crease angle, and finalizes.
/// `mesh` is already scaled.
Wireframe MeshToWireframe(TriangleMesh mesh, const CadOptions& options, const std::string& path,
                          std::vector<std::string>* notes);

}  // namespace tribors::tools::cad
