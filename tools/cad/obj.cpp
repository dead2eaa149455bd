// Wavefront OBJ: `v x y z [w | r g b]` and `f` with `i`, `i/t`, `i//n` or `i/t/n` references
// (1-based; negative = relative to the vertices read so far). Polygons with more than three
// vertices are ear-clipped. Everything else (vt, vn, g, o, s, usemtl, mtllib, l, ...) is ignored.

#include <limits>

#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools::cad {

TriangleMesh ReadObj(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes) {
  TriangleMesh mesh;
  struct Face {
    std::vector<std::int64_t> refs;  // 0-based, maybe >= vertex count (forward reference)
    int line;
  };
  std::vector<Face> faces;
  LineReader reader(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  auto fail = [&](const std::string& message) {
    throw InputError(Where(path, reader.line(), message));
  };
  while (reader.Next(&line)) {
    const std::size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    SplitTokens(line, &tok);
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      // x y z, x y z w, or x y z r g b (vertex colours): 5 or 7 values are a line that lost or
      // gained a number, which would otherwise shift into the next vertex unseen.
      const std::size_t values = tok.size() - 1;
      if (values != 3 && values != 4 && values != 6) {
        fail("expected 'v x y z', 'v x y z w' or 'v x y z r g b', found " + std::to_string(values) +
             " values");
      }
      Eigen::Vector3d v;
      for (int c = 0; c < 3; ++c) {
        if (!ParseDouble(tok[static_cast<std::size_t>(c) + 1], &v[c])) {
          fail("bad number " + Quote(tok[static_cast<std::size_t>(c) + 1]) +
               " (expected a finite vertex coordinate)");
        }
      }
      for (std::size_t c = 4; c < tok.size(); ++c) {
        double extra = 0;
        if (!ParseDouble(tok[c], &extra)) fail("bad number " + Quote(tok[c]));
      }
      if (mesh.vertices.size() >= std::numeric_limits<std::uint32_t>::max())
        fail("too many vertices");
      mesh.vertices.push_back(v);
    } else if (tok[0] == "f" || tok[0] == "fo") {
      if (tok.size() < 4) {
        fail("face with " + std::to_string(tok.size() - 1) + " vertices, expected at least 3");
      }
      Face face{{}, reader.line()};
      for (std::size_t i = 1; i < tok.size(); ++i) {
        const std::string_view ref = tok[i].substr(0, tok[i].find('/'));
        std::int64_t index = 0;
        if (!ParseInt(ref, &index) || index == 0) {
          fail("bad vertex reference " + Quote(tok[i]) +
               " (expected a non-zero index, as in 3, "
               "3/1, 3//2 or -1)");
        }
        if (index < 0) {
          index += static_cast<std::int64_t>(mesh.vertices.size());
          if (index < 0) {
            fail("vertex reference " + Quote(tok[i]) + " points before the first vertex (" +
                 std::to_string(mesh.vertices.size()) + " read so far)");
          }
        } else {
          index -= 1;
        }
        face.refs.push_back(index);
      }
      faces.push_back(std::move(face));
    }
  }
  std::size_t degenerate = 0;
  std::vector<std::uint32_t> loop;
  for (const Face& face : faces) {
    loop.clear();
    for (const auto r : face.refs) {
      if (r >= static_cast<std::int64_t>(mesh.vertices.size())) {
        throw InputError(Where(path, face.line,
                               "vertex index " + std::to_string(r + 1) + " out of range (" +
                                   std::to_string(mesh.vertices.size()) + " vertices)"));
      }
      loop.push_back(static_cast<std::uint32_t>(r));
    }
    if (!AddPolygon(&mesh, loop)) ++degenerate;
  }
  if (degenerate > 0 && notes) {
    notes->push_back(Where(path, 0, std::to_string(degenerate) + " face(s) without area dropped"));
  }
  if (mesh.triangles.empty()) throw InputError(Where(path, 0, "OBJ with no faces"));
  return mesh;
}

}  // namespace tribors::tools::cad
