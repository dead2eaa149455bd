#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>

#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

using test::DataPath;
using test::TempDir;
using test::VispPath;

constexpr double kTol = 1e-9;

struct Mesh {
  std::vector<Eigen::Vector3d> v;
  std::vector<std::array<int, 3>> t;  // outward-facing (counter-clockwise from outside)
};

/// Cube [0, size]^3 as 12 triangles.
Mesh CubeMesh(double size) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.v.emplace_back((i & 1) * size, ((i >> 1) & 1) * size, ((i >> 2) & 1) * size);
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.t.push_back({q[0], q[1], q[2]});
    m.t.push_back({q[0], q[2], q[3]});
  }
  return m;
}

/// Two unit squares side by side in x, the second one bent about the line x = 1 by `deg`.
Mesh BentStrip(double deg) {
  const double a = deg * std::numbers::pi / 180.0;
  Mesh m;
  m.v = {{0, 0, 0},
         {1, 0, 0},
         {1, 1, 0},
         {0, 1, 0},
         {1 + std::cos(a), 0, std::sin(a)},
         {1 + std::cos(a), 1, std::sin(a)}};
  m.t = {{0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}};
  return m;
}

std::string Write(const std::string& name, const std::string& content) {
  const std::string path = TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << content;
  return path;
}

std::string AsciiStl(const Mesh& m) {
  std::string s = "solid cube\n";
  char buf[256];
  for (const auto& t : m.t) {
    s += "  facet normal 0 0 0\n    outer loop\n";
    for (const int i : t) {
      std::snprintf(buf, sizeof buf, "      vertex %.17g %.17g %.17g\n", m.v[i].x(), m.v[i].y(),
                    m.v[i].z());
      s += buf;
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid cube\n";
}

template <typename T>
void Put(std::string* s, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  s->append(bytes, sizeof(T));
}

template <typename T>
void PutBig(std::string* s, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  for (std::size_t i = sizeof(T); i-- > 0;)
    s->push_back(bytes[i]);
}

std::string BinaryStl(const Mesh& m) {
  // The header starts with "solid", as many exporters write it: detection must not be fooled.
  std::string s = "solid binary cube written by cad_test";
  s.resize(80, ' ');
  Put<std::uint32_t>(&s, static_cast<std::uint32_t>(m.t.size()));
  for (const auto& t : m.t) {
    for (int k = 0; k < 3; ++k)
      Put<float>(&s, 0.0f);
    for (const int i : t) {
      for (int c = 0; c < 3; ++c)
        Put<float>(&s, static_cast<float>(m.v[i][c]));
    }
    Put<std::uint16_t>(&s, 0);
  }
  return s;
}

std::string Obj(const Mesh& m, bool quads_with_slashes) {
  std::string s = "# cube\no cube\nmtllib none.mtl\n";
  char buf[256];
  for (const auto& v : m.v) {
    std::snprintf(buf, sizeof buf, "v %.17g %.17g %.17g\n", v.x(), v.y(), v.z());
    s += buf;
  }
  s += "vt 0 0\nvn 0 0 1\ns off\n";
  if (!quads_with_slashes) {
    for (const auto& t : m.t)
      s += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " +
           std::to_string(t[2] + 1) + "\n";
    return s;
  }
  // Quads from the triangle pairs, with v/vt/vn, v//vn and negative (relative) references.
  const int n = static_cast<int>(m.v.size());
  for (std::size_t i = 0; i + 1 < m.t.size(); i += 2) {
    const auto& a = m.t[i];
    const int q[4] = {a[0], a[1], a[2], m.t[i + 1][2]};
    s += "f";
    for (int k = 0; k < 4; ++k) {
      if (i % 4 == 0) {
        s += " " + std::to_string(q[k] + 1) + "/1/1";
      } else if (k % 2 == 0) {
        s += " " + std::to_string(q[k] - n) + "//1";
      } else {
        s += " " + std::to_string(q[k] + 1);
      }
    }
    s += "\n";
  }
  return s;
}

std::string PlyHeader(const char* format, const Mesh& m, bool with_extras) {
  std::string s = std::string("ply\nformat ") + format + " 1.0\ncomment written by cad_test\n";
  s += "element vertex " + std::to_string(m.v.size()) + "\n";
  s += with_extras ? "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
                   : "property float x\nproperty float y\nproperty float z\n";
  s += "element face " + std::to_string(m.t.size()) + "\n";
  s += "property list uchar int vertex_indices\n";
  if (with_extras)
    s += "property float quality\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n";
  return s + "end_header\n";
}

std::string AsciiPly(const Mesh& m) {
  std::string s = PlyHeader("ascii", m, false);
  char buf[256];
  for (const auto& v : m.v) {
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g\n", v.x(), v.y(), v.z());
    s += buf;
  }
  for (const auto& t : m.t)
    s += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
         "\n";
  return s;
}

std::string BinaryPly(const Mesh& m, bool big) {
  std::string s = PlyHeader(big ? "binary_big_endian" : "binary_little_endian", m, true);
  auto put_d = [&](double x) { big ? PutBig(&s, x) : Put(&s, x); };
  auto put_i = [&](std::int32_t x) { big ? PutBig(&s, x) : Put(&s, x); };
  auto put_f = [&](float x) { big ? PutBig(&s, x) : Put(&s, x); };
  for (const auto& v : m.v) {
    put_d(v.x());
    put_d(v.y());
    put_d(v.z());
    s.push_back(static_cast<char>(200));  // red
  }
  for (const auto& t : m.t) {
    s.push_back(3);
    for (const int i : t)
      put_i(i);
    put_f(0.5f);  // quality
  }
  put_i(0);  // the edge element, read past
  put_i(1);
  return s;
}

void ExpectCube(const Wireframe& w, double size, const std::string& what) {
  EXPECT_EQ(w.vertices.size(), 8u) << what;
  EXPECT_EQ(w.edges.size(), 12u) << what;
  ASSERT_EQ(w.faces.size(), 6u) << what;
  EXPECT_EQ(w.triangles.size(), 12u) << what;
  std::vector<int> per_face(6, 0);
  for (const auto& t : w.triangles)
    ++per_face[t.face];
  for (const int n : per_face)
    EXPECT_EQ(n, 2) << what;
  for (const auto& e : w.edges) {
    EXPECT_NE(e.face0, kNoFace) << what;
    EXPECT_NE(e.face1, kNoFace) << what;
    EXPECT_NEAR((w.vertices[e.a] - w.vertices[e.b]).norm(), size, 1e-6 * size) << what;
  }
  EXPECT_NEAR(w.Diameter(), std::sqrt(3.0) * size, 1e-6 * size) << what;
}

/// The InputError message of loading `path`, or "" when it loaded.
std::string LoadError(const std::string& path) {
  try {
    LoadCad(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(CadTest, VispCubeCao) {
  const Wireframe w = LoadCad(VispPath("mbt/cube.cao"));
  EXPECT_EQ(w.name, "cube");
  EXPECT_EQ(w.vertices.size(), 8u);
  EXPECT_EQ(w.edges.size(), 12u);
  EXPECT_EQ(w.faces.size(), 6u);
  EXPECT_EQ(w.triangles.size(), 12u);
  for (const auto& e : w.edges) {
    EXPECT_NE(e.face1, kNoFace);
    EXPECT_NEAR((w.vertices[e.a] - w.vertices[e.b]).norm(), 0.084, kTol);
  }
  EXPECT_TRUE(w.BoundsMin().isApprox(Eigen::Vector3d(-0.084, 0, 0)));
  EXPECT_TRUE(w.BoundsMax().isApprox(Eigen::Vector3d(0, 0.084, 0.084)));
}

TEST(CadTest, VispChateauLoadsItsPartsWithNames) {
  std::vector<std::string> notes;
  const Wireframe w = LoadCad(VispPath("mbt-depth/Castle-simu/Models/chateau.cao"), {}, &notes);
  EXPECT_EQ(w.name, "chateau");
  // chateau_floor.cao: 6 points, one hexagonal face; chateau_tower.cao: 8 points, 4 quads.
  EXPECT_EQ(w.vertices.size(), 14u);
  ASSERT_EQ(w.faces.size(), 5u);
  std::set<std::string> names;
  for (const auto& f : w.faces)
    names.insert(f.name);
  EXPECT_EQ(names, (std::set<std::string>{"floor", "tower_front", "tower_left", "tower_right",
                                          "tower_back"}));
  EXPECT_EQ(w.faces[0].name, "floor");
  EXPECT_EQ(w.faces[0].vertices.size(), 6u);
  EXPECT_EQ(w.edges.size(), 6u + 12u);  // floor outline + the tower's open box of 4 quads
  EXPECT_EQ(w.triangles.size(), 4u + 4u * 2u);
  EXPECT_NEAR(w.BoundsMin().x(), -0.14487, kTol);
  EXPECT_NEAR(w.BoundsMax().y(), 0.17876, kTol);
  EXPECT_NEAR(w.BoundsMin().z(), -0.10100, kTol);
}

TEST(CadTest, CaoLinesFacesFromLinesLoadTransformsAndScale) {
  const std::string dir = TempDir() + "/cao";
  std::filesystem::create_directories(dir + "/parts");
  // A unit square as 4 named lines and a face from those lines (listed out of order), plus a
  // wire; the part is loaded twice, once moved by t and turned 90 degrees about z.
  std::ofstream(dir + "/parts/square.cao") << "V1\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                                              "4\n0 1 name=bottom\n2 3\n1 2 name=right # c\n3 0\n"
                                              "1\n4 0 2 1 3 name=square\n0\n0\n0\n";
  std::ofstream(dir + "/two.cao") << "# two squares\nV1\nload(\"parts/square.cao\")\n"
                                     "load(\"parts/square.cao\", t=[10; 0; 0], tu=[0; 0; 90deg])\n"
                                     "2\n0 0 5\n0 0 6\n1\n0 1 name=mast\n0\n0\n";
  const Wireframe w = LoadCad(dir + "/two.cao", {0.5, 20.0});
  EXPECT_EQ(w.vertices.size(), 10u);
  EXPECT_EQ(w.edges.size(), 9u);
  ASSERT_EQ(w.faces.size(), 2u);
  EXPECT_EQ(w.faces[0].name, "square");
  EXPECT_EQ(w.faces[0].vertices.size(), 4u);
  EXPECT_EQ(w.edges[0].name, "bottom");
  EXPECT_EQ(w.edges[0].face0, 0);
  EXPECT_EQ(w.edges[8].name, "mast");
  EXPECT_EQ(w.edges[8].face0, kNoFace);
  // Second square: (1, 0, 0) -> R_z(90) (1, 0, 0) + (10, 0, 0) = (10, 1, 0), scaled by 0.5.
  EXPECT_TRUE(w.vertices[5].isApprox(Eigen::Vector3d(5.0, 0.5, 0.0), 1e-12));
  EXPECT_TRUE(w.BoundsMax().isApprox(Eigen::Vector3d(5.0, 0.5, 3.0), 1e-12));
}

TEST(CadTest, CubeMeshesInEveryFormat) {
  const Mesh cube = CubeMesh(0.1);
  const Mesh cube_mm = CubeMesh(100.0);
  ExpectCube(LoadCad(Write("cube_ascii.stl", AsciiStl(cube))), 0.1, "ascii stl");
  ExpectCube(LoadCad(Write("cube_binary.stl", BinaryStl(cube))), 0.1, "binary stl");
  ExpectCube(LoadCad(Write("CUBE_UPPER.STL", BinaryStl(cube))), 0.1, "upper-case extension");
  ExpectCube(LoadCad(Write("cube.obj", Obj(cube, false))), 0.1, "obj triangles");
  ExpectCube(LoadCad(Write("cube_quads.obj", Obj(cube, true))), 0.1, "obj quads v/vt/vn, -n");
  ExpectCube(LoadCad(Write("cube_ascii.ply", AsciiPly(cube))), 0.1, "ascii ply");
  ExpectCube(LoadCad(Write("cube_le.ply", BinaryPly(cube, false))), 0.1, "binary le ply");
  ExpectCube(LoadCad(Write("cube_be.ply", BinaryPly(cube, true))), 0.1, "binary be ply");
  ExpectCube(LoadCad(Write("cube_mm.stl", BinaryStl(cube_mm)), {0.001, 20.0}), 0.1, "mm scaled");
  EXPECT_EQ(LoadCad(Write("cube_named.obj", Obj(cube, false))).name, "cube_named");
}

// A vertex that no triangle uses, far away (a stray point in an exported OBJ): the weld distance
// came from the extent of every vertex, and a 1 m x 1 m x 5 mm plate with a point at 20 km
// welded into one 4-vertex face. The extent is now the triangles'.
TEST(CadTest, AStrayVertexFarAwayDoesNotWeldThePartFlat) {
  Mesh plate = CubeMesh(1.0);
  for (auto& v : plate.v)
    v.z() *= 0.005;
  std::string obj = Obj(plate, false);
  obj += "v 20000 0 0\n";
  std::vector<std::string> notes;
  const Wireframe w = LoadCad(Write("stray.obj", obj), {}, &notes);
  EXPECT_EQ(w.vertices.size(), 8u);
  EXPECT_EQ(w.faces.size(), 6u);
  EXPECT_EQ(w.edges.size(), 12u);
  bool noted = false;
  for (const auto& n : notes)
    noted = noted || n.find("1 vertices that no triangle uses were ignored") != std::string::npos;
  EXPECT_TRUE(noted);
}

// Units are metres: a part read 100 m across was most likely exported in millimetres, and
// nothing suggested --scale 0.001 (a model trained on it finds nothing).
// A .cao face repeated (a copied line, or the face given once from each side) is dropped with a
// note naming both lines; a face out of plane by more than 0.1% of the part (a mistyped point;
// accepted up to 1%) is named in a note. Both used to load without a word.
TEST(CadTest, CaoRepeatedAndSkewedFacesAreNamedInNotes) {
  const std::string square = "V1\n5\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n0\n0\n";
  std::vector<std::string> notes;
  const Wireframe w = LoadCad(
      Write("repeated.cao", square + "3\n4 0 1 2 3\n3 0 1 4\n4 3 2 1 0\n0\n0\n"), {}, &notes);
  EXPECT_EQ(w.faces.size(), 2u);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("repeated.cao:13: face repeats the face of"), std::string::npos)
      << notes[0];
  EXPECT_NE(notes[0].find("repeated.cao:11 (the same points): dropped"), std::string::npos)
      << notes[0];
  notes.clear();
  // Point 2 lifted by 20 mm: 5 mm from the mean plane, 0.29% of the 1.73 m part: noted, loaded.
  const std::string skewed = "V1\n5\n0 0 0\n1 0 0\n1 1 0.02\n0 1 0\n0 0 1\n0\n0\n";
  EXPECT_EQ(LoadCad(Write("skewed.cao", skewed + "2\n4 0 1 2 3\n3 0 1 4\n0\n0\n"), {}, &notes)
                .faces.size(),
            2u);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("skewed.cao:11: face is out of plane by 0.005 m (0.29%"),
            std::string::npos)
      << notes[0];
  notes.clear();
  LoadCad(Write("flat.cao", square + "2\n4 0 1 2 3\n3 0 1 4\n0\n0\n"), {}, &notes);
  EXPECT_TRUE(notes.empty()) << notes[0];
}

TEST(CadTest, APartTensOfMetresAcrossGetsTheScaleHint) {
  std::vector<std::string> notes;
  LoadCad(Write("cube_in_mm.stl", BinaryStl(CubeMesh(100.0))), {}, &notes);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("the part is 173.2 m across (units are metres): for a file in "
                          "millimetres give --scale 0.001"),
            std::string::npos)
      << notes[0];
  notes.clear();
  LoadCad(Write("cube_scaled.stl", BinaryStl(CubeMesh(100.0))), {0.001, 20.0}, &notes);
  EXPECT_TRUE(notes.empty());
}

TEST(CadTest, MeshEdgesFollowTheCreaseAngle) {
  const Wireframe gentle = LoadCad(Write("bend10.stl", AsciiStl(BentStrip(10.0))));
  EXPECT_EQ(gentle.faces.size(), 2u);  // not coplanar, so two faces ...
  EXPECT_EQ(gentle.edges.size(), 6u);  // ... but the 10 degree bend is no edge
  for (const auto& e : gentle.edges) {
    const bool bend = (gentle.vertices[e.a].x() == 1.0 && gentle.vertices[e.b].x() == 1.0);
    EXPECT_FALSE(bend);
    EXPECT_EQ(e.face1, kNoFace);  // outline edges have one face
  }
  const Wireframe sharp = LoadCad(Write("bend30.stl", AsciiStl(BentStrip(30.0))));
  ASSERT_EQ(sharp.edges.size(), 7u);
  int bends = 0;
  for (const auto& e : sharp.edges) {
    if (std::abs(sharp.vertices[e.a].x() - 1.0) < kTol &&
        std::abs(sharp.vertices[e.b].x() - 1.0) < kTol) {
      ++bends;
      EXPECT_NE(e.face0, kNoFace);
      EXPECT_NE(e.face1, kNoFace);
    }
  }
  EXPECT_EQ(bends, 1);
  // The threshold is an option.
  EXPECT_EQ(LoadCad(Write("bend30b.stl", AsciiStl(BentStrip(30.0))), {1.0, 40.0}).edges.size(), 6u);
  // Coplanar: one face of 4 triangles.
  const Wireframe flat = LoadCad(Write("bend0.stl", AsciiStl(BentStrip(0.0))));
  EXPECT_EQ(flat.faces.size(), 1u);
  EXPECT_EQ(flat.triangles.size(), 4u);
  EXPECT_EQ(flat.edges.size(), 6u);
}

TEST(CadTest, ObjNonConvexPolygonIsEarClipped) {
  const std::string obj = "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 1 1 0\nv 1 2 0\nv 0 2 0\nf 1 2 3 4 5 6\n";
  const Wireframe w = LoadCad(Write("l.obj", obj));
  EXPECT_EQ(w.faces.size(), 1u);
  EXPECT_EQ(w.edges.size(), 6u);
  ASSERT_EQ(w.triangles.size(), 4u);
  double area = 0;
  for (const auto& t : w.triangles) {
    const auto& a = w.vertices[t.v[0]];
    area += 0.5 * (w.vertices[t.v[1]] - a).cross(w.vertices[t.v[2]] - a).norm();
  }
  EXPECT_NEAR(area, 3.0, 1e-12);
}

struct Malformed {
  const char* file;
  const char* where;  ///< expected `file:line:` (or `file: byte` for binary files)
  const char* what;   ///< expected part of the message
};

TEST(CadTest, MalformedFilesNameFileAndLine) {
  const Malformed cases[] = {
      {"bad_count.cao", "bad_count.cao:12:", "expected 3 values for points"},
      {"index_out_of_range.cao", "index_out_of_range.cao:10:", "point index 9 out of range"},
      {"garbage_number.cao", "garbage_number.cao:4:", "bad number '0x1g'"},
      {"cycle_a.cao", "cycle_b.cao:3:", "load() cycle"},
      {"index_out_of_range.obj", "index_out_of_range.obj:6:", "vertex index 4 out of range"},
      {"garbage_number.obj", "garbage_number.obj:3:", "bad number 'nan'"},
      {"garbage_number.stl", "garbage_number.stl:12:", "bad number '1.5.2'"},
      {"bad_count.ply", "bad_count.ply:14:", "unexpected end of file"},
      {"huge_count.ply", "huge_count.ply:7:", "announces 1000000000000 entries"},
      {"truncated.stl", "truncated.stl: ", "truncated binary STL"},
      {"huge_count.stl", "huge_count.stl: ", "announces 4294967295 triangles"},
  };
  for (const auto& c : cases) {
    const std::string message = LoadError(DataPath(std::string("cad/") + c.file));
    EXPECT_NE(message.find(c.where), std::string::npos) << c.file << ": " << message;
    EXPECT_NE(message.find(c.what), std::string::npos) << c.file << ": " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << c.file << ": " << message;
  }
}

TEST(CadTest, MalformedInputFromTheTest) {
  // Binary PLY truncated inside the face list.
  const Mesh cube = CubeMesh(1.0);
  std::string ply = BinaryPly(cube, false);
  ply.resize(ply.size() - 40);
  EXPECT_NE(LoadError(Write("cut.ply", ply)).find("truncated binary PLY"), std::string::npos);
  // Binary PLY with bytes after the last element: junk, or a header that announces fewer faces
  // than the file holds (both loaded silently, the faces past the count dropped).
  std::string junk = BinaryPly(cube, false) + std::string(200, 'j');
  EXPECT_NE(LoadError(Write("junk.ply", junk)).find("200 bytes after the last element"),
            std::string::npos);
  std::string fewer = BinaryPly(cube, true);
  const std::size_t count = fewer.find("element face 12");
  ASSERT_NE(count, std::string::npos);
  fewer.replace(count, 15, "element face 10");
  EXPECT_NE(LoadError(Write("fewer.ply", fewer)).find("bytes after the last element"),
            std::string::npos);
  // Binary PLY with an out-of-range index.
  std::string bad = PlyHeader("binary_little_endian", cube, false);
  for (const auto& v : cube.v) {
    for (int c = 0; c < 3; ++c)
      Put<float>(&bad, static_cast<float>(v[c]));
  }
  for (std::size_t t = 0; t < cube.t.size(); ++t) {
    bad.push_back(3);
    for (const int i : cube.t[t])
      Put<std::int32_t>(&bad, t == 5 ? 42 : i);
  }
  EXPECT_NE(LoadError(Write("range.ply", bad)).find("vertex index 42 out of range"),
            std::string::npos);
  // A binary STL with a NaN coordinate.
  std::string stl = BinaryStl(cube);
  const float nan = std::nanf("");
  std::memcpy(stl.data() + 84 + 50 * 3 + 12 + 4, &nan, 4);
  EXPECT_NE(LoadError(Write("nan.stl", stl)).find("non-finite"), std::string::npos);
  // Missing, empty, and unsupported files; bad options.
  EXPECT_NE(LoadError(TempDir() + "/missing.stl").find("cannot open"), std::string::npos);
  EXPECT_NE(LoadError(Write("empty.obj", "")).find("no faces"), std::string::npos);
  EXPECT_NE(LoadError(Write("empty.stl", "")).find("neither ASCII STL"), std::string::npos);
  EXPECT_NE(LoadError(Write("model.step", "ISO-10303-21;")).find("unsupported CAD format"),
            std::string::npos);
  EXPECT_NE(LoadError(Write("v.cao", "V7\n")).find("v.cao:1: bad header 'V7'"), std::string::npos);
  EXPECT_NE(LoadError(Write("count.cao", "V1\n3 1 2\n")).find("count.cao:2: expected one number"),
            std::string::npos);
  EXPECT_NE(LoadError(Write("cut.cao", "V1\n3\n0 0 0\n1 0 0\n"))
                .find("cut.cao:4: unexpected end of file, expected more points"),
            std::string::npos);
  EXPECT_NE(LoadError(Write("open.cao",
                            "V1\n3\n0 0 0\n1 0 0\n0 1 0\n3\n0 1\n1 2\n0 2\n1\n"
                            "3 0 1 1\n0\n"))
                .find("open.cao:11: the lines of this face do not form a closed loop"),
            std::string::npos);
  EXPECT_NE(LoadError(Write("flat.cao", "V1\n3\n0 0 0\n1 0 0\n2 0 0\n0\n0\n1\n3 0 1 2 name=thin\n"))
                .find("flat.cao:9: face 'thin': degenerate"),
            std::string::npos);
  // OBJ vertex lines with 5 or 7 values (a number lost or gained); 4 (w) and 6 (r g b) load.
  for (const char* v : {"v 0 0 0 1 2", "v 0 0 0 0.5 0.5 0.5 1"}) {
    const std::string obj = std::string(v) + "\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    EXPECT_NE(LoadError(Write("values.obj", obj))
                  .find("values.obj:1: expected 'v x y z', 'v x y z w' or 'v x y z r g b', found"),
              std::string::npos)
        << v;
  }
  for (const char* v : {"v 0 0 0 1", "v 0 0 0 0.5 0.5 0.5"})
    EXPECT_EQ(LoadCad(Write("ok_values.obj", std::string(v) + "\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
                  .faces.size(),
              1u)
        << v;
  // A second vertex element (its vertices were dropped without a word), coordinates beyond
  // 1e6 (the diameter overflowed: "edge: zero length"), a load() turned by 1e300 radians (every
  // vertex NaN, blamed on the loaded file).
  EXPECT_NE(LoadError(Write("twovert.ply",
                            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                            "property float y\nproperty float z\nelement vertex 1\n"
                            "property float x\nproperty float y\nproperty float z\n"
                            "element face 1\nproperty list uchar int vertex_indices\n"
                            "end_header\n0 0 0\n1 0 0\n0 1 0\n5 5 5\n3 0 1 2\n"))
                .find("twovert.ply:7: a second element 'vertex'"),
            std::string::npos);
  EXPECT_NE(LoadError(Write("huge.cao", "V1\n3\n0 0 0\n1e200 0 0\n0 1 0\n0\n0\n1\n3 0 1 2\n"))
                .find("a coordinate beyond 1e6"),
            std::string::npos);
  Write("inner.cao", "V1\n3\n0 0 0\n1 0 0\n0 1 0\n0\n0\n1\n3 0 1 2\n");
  EXPECT_NE(
      LoadError(Write("turned.cao", "V1\nload(\"inner.cao\", tu=[1e300; 1e300; 0])\n0\n0\n0\n0\n"))
          .find("turned.cao:2: load(): tu=[...] beyond 1e3 radians"),
      std::string::npos);
  try {
    LoadCad(Write("ok.obj", Obj(cube, false)), {-1.0, 20.0});
    ADD_FAILURE() << "negative scale accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--scale"), std::string::npos);
  }
}

TEST(CadTest, CadInfoCommand) {
  CLI::App app{"tribors"};
  AddCadCommand(app);
  const std::string file = VispPath("mbt/cube.cao");
  std::vector<std::string> args = {"tribors", "cad", "info", file, "--scale", "1000", "--json"};
  std::vector<char*> argv;
  for (auto& a : args)
    argv.push_back(a.data());
  testing::internal::CaptureStdout();
  app.parse(static_cast<int>(argv.size()), argv.data());
  const std::string out = testing::internal::GetCapturedStdout();
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["vertices"], 8);
  EXPECT_EQ(j["edges"], 12);
  EXPECT_EQ(j["faces"], 6);
  EXPECT_EQ(j["triangles"], 12);
  EXPECT_NEAR(j["diameter_m"].get<double>(), 84.0 * std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(j["bounds_min_m"][0].get<double>(), -84.0, 1e-9);

  CLI::App bad{"tribors"};
  AddCadCommand(bad);
  std::vector<std::string> bad_args = {"tribors", "cad", "info", DataPath("cad/truncated.stl")};
  std::vector<char*> bad_argv;
  for (auto& a : bad_args)
    bad_argv.push_back(a.data());
  EXPECT_THROW(bad.parse(static_cast<int>(bad_argv.size()), bad_argv.data()), InputError);
}

}  // namespace
}  // namespace tribors::tools
