// STL, binary and ASCII. A binary file may begin with "solid" too (many exporters write it into
// the 80-byte header), so the decision rests on the size: a binary file is exactly
// 84 + 50 x (triangle count in bytes 80..83) long. Otherwise a file that begins with "solid" and
// contains "facet" or "endsolid" is ASCII; anything else is read as binary and must be at least
// as long as its header announces.

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>

#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools::cad {
namespace {

std::uint32_t U32Le(const char* p) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i)
    v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

float F32Le(const char* p) {
  return std::bit_cast<float>(U32Le(p));
}

bool StartsWithSolid(const std::string& data) {
  std::size_t i = 0;
  while (i < data.size() &&
         (data[i] == ' ' || data[i] == '\t' || data[i] == '\r' || data[i] == '\n')) {
    ++i;
  }
  return data.compare(i, 5, "solid") == 0;
}

bool LooksAscii(const std::string& data) {
  if (!StartsWithSolid(data)) return false;
  const std::size_t probe = std::min<std::size_t>(data.size(), 4096);
  for (std::size_t i = 0; i < probe; ++i) {
    if (data[i] == '\0') return false;
  }
  return data.find("facet") != std::string::npos || data.find("endsolid") != std::string::npos;
}

TriangleMesh ReadBinary(const std::string& path, const std::string& data,
                        std::vector<std::string>* notes) {
  if (data.size() < 84) {
    throw InputError(Where(path, 0,
                           "file of " + std::to_string(data.size()) +
                               " bytes is neither ASCII STL ('solid ...') nor binary STL (an "
                               "80-byte header and a triangle count)"));
  }
  const std::uint64_t n = U32Le(data.data() + 80);
  const std::uint64_t need = 84 + 50 * n;
  if (data.size() < need) {
    throw InputError(Where(
        path, 0,
        "truncated binary STL: the header (byte 80) announces " + std::to_string(n) +
            " triangles, " + std::to_string(need) + " bytes, but the file has " +
            std::to_string(data.size()) + " (triangle " + std::to_string((data.size() - 84) / 50) +
            " is cut at byte " + std::to_string(84 + 50 * ((data.size() - 84) / 50)) + ")"));
  }
  if (n == 0) throw InputError(Where(path, 0, "binary STL with no triangles"));
  if (data.size() > need && notes) {
    notes->push_back(Where(
        path, 0, std::to_string(data.size() - need) + " bytes after the last triangle ignored"));
  }
  TriangleMesh mesh;
  mesh.vertices.reserve(3 * n);
  mesh.triangles.reserve(n);
  for (std::uint64_t t = 0; t < n; ++t) {
    const char* rec = data.data() + 84 + 50 * t;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d v;
      for (int c = 0; c < 3; ++c)
        v[c] = F32Le(rec + 12 + 12 * k + 4 * c);
      if (!v.allFinite()) {
        throw InputError(Where(path, 0,
                               "byte " + std::to_string(84 + 50 * t + 12 + 12 * k) + ": triangle " +
                                   std::to_string(t) + " has a non-finite vertex coordinate"));
      }
      mesh.vertices.push_back(v);
    }
    const auto base = static_cast<std::uint32_t>(3 * t);
    mesh.triangles.push_back({base, base + 1, base + 2});
  }
  return mesh;
}

class AsciiReader {
 public:
  AsciiReader(const std::string& path, const std::string& data) : path_(path), tokens_(data) {}

  TriangleMesh Read() {
    TriangleMesh mesh;
    std::string_view tok;
    int solids = 0;
    while (tokens_.Next(&tok)) {
      if (tok != "solid") Fail("expected 'solid', found " + Quote(tok));
      ++solids;
      SkipRestOfLine();
      for (;;) {
        Expect(&tok, "'facet' or 'endsolid'");
        if (tok == "endsolid") {
          SkipRestOfLine();
          break;
        }
        if (tok != "facet") Fail("expected 'facet' or 'endsolid', found " + Quote(tok));
        Keyword("normal");
        for (int c = 0; c < 3; ++c) {
          Expect(&tok, "a normal component");
          // The normal is recomputed from the vertices; exporters write nan for degenerate
          // facets, so any number will do here.
          double v = 0;
          const std::string_view num = (!tok.empty() && tok[0] == '+') ? tok.substr(1) : tok;
          const auto [ptr, ec] = std::from_chars(num.data(), num.data() + num.size(), v);
          if (num.empty() || ec != std::errc() || ptr != num.data() + num.size()) {
            Fail("bad number " + Quote(tok) + " (expected the facet normal)");
          }
        }
        Keyword("outer");
        Keyword("loop");
        std::vector<std::uint32_t> loop;
        for (;;) {
          Expect(&tok, "'vertex' or 'endloop'");
          if (tok == "endloop") break;
          if (tok != "vertex") Fail("expected 'vertex' or 'endloop', found " + Quote(tok));
          Eigen::Vector3d v;
          for (int c = 0; c < 3; ++c) {
            Expect(&tok, "a vertex coordinate");
            if (!ParseDouble(tok, &v[c])) {
              Fail("bad number " + Quote(tok) + " (expected a finite vertex coordinate)");
            }
          }
          loop.push_back(static_cast<std::uint32_t>(mesh.vertices.size()));
          mesh.vertices.push_back(v);
        }
        if (loop.size() < 3) {
          Fail("facet with " + std::to_string(loop.size()) + " vertices, expected 3");
        }
        AddPolygon(&mesh, loop);  // a zero-area facet is dropped
        Keyword("endfacet");
      }
    }
    if (solids == 0) Fail("empty file, expected 'solid'");
    if (mesh.triangles.empty()) Fail("STL with no (non-degenerate) facets");
    return mesh;
  }

 private:
  [[noreturn]] void Fail(const std::string& message) {
    throw InputError(Where(path_, tokens_.line(), message));
  }
  void Expect(std::string_view* tok, const char* what) {
    if (!tokens_.Next(tok)) Fail(std::string("unexpected end of file, expected ") + what);
  }
  void Keyword(const char* word) {
    std::string_view tok;
    Expect(&tok, word);
    if (tok != word) Fail(std::string("expected '") + word + "', found " + Quote(tok));
  }
  // Names after solid/endsolid run to the end of the line.
  void SkipRestOfLine() {
    const int line = tokens_.line();
    TokenStream probe = tokens_;
    std::string_view tok;
    while (probe.Next(&tok) && probe.line() == line)
      tokens_ = probe;
  }

  const std::string& path_;
  TokenStream tokens_;
};

}  // namespace

TriangleMesh ReadStl(const std::string& path, const std::string& data,
                     std::vector<std::string>* notes) {
  if (data.size() >= 84) {
    const std::uint64_t n = U32Le(data.data() + 80);
    if (data.size() == 84 + 50 * n) return ReadBinary(path, data, notes);
  }
  if (LooksAscii(data)) return AsciiReader(path, data).Read();
  return ReadBinary(path, data, notes);
}

}  // namespace tribors::tools::cad
