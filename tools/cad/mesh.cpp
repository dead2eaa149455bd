// Triangle mesh -> wireframe: weld coincident vertices, drop degenerate and duplicate triangles,
// merge adjacent coplanar triangles into faces (region growing from the largest triangles), and
// keep the edges that a camera can see as lines: creases sharper than the crease angle, mesh
// boundaries and non-manifold edges.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <unordered_map>
#include <unordered_set>

#include "tools/cad/cad_internal.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools::cad {
namespace {

constexpr double kWeldRel = 1e-6;          // weld distance / model diameter
constexpr double kCoplanarDeg = 1.0;       // faces: triangles within this angle of the face plane
constexpr double kCoplanarDistRel = 1e-5;  // ... and this distance / model diameter from it
constexpr double kPlanarityRel = 1e-4;     // Finalize() tolerance / model diameter

std::uint64_t PairKey(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

struct CellHash {
  std::size_t operator()(const std::array<std::int64_t, 3>& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (const auto v : k)
      h = (h ^ static_cast<std::uint64_t>(v)) * 1099511628211ull;
    return static_cast<std::size_t>(h);
  }
};

struct TripleHash {
  std::size_t operator()(const std::array<std::uint32_t, 3>& k) const {
    return static_cast<std::size_t>((static_cast<std::uint64_t>(k[0]) * 73856093u) ^
                                    (static_cast<std::uint64_t>(k[1]) * 19349663u) ^
                                    (static_cast<std::uint64_t>(k[2]) * 83492791u));
  }
};

struct EdgeRec {
  std::uint32_t a = 0, b = 0;
  std::uint32_t tri[2] = {0, 0};
  std::uint32_t third[2] = {0, 0};
  std::uint32_t count = 0;
  double bend_deg = 0;  // 180 - angle between the two half-planes (0 = flat)
};

}  // namespace

Wireframe MeshToWireframe(TriangleMesh mesh, const CadOptions& options, const std::string& path,
                          std::vector<std::string>* notes) {
  auto note = [&](const std::string& message) {
    if (notes) notes->push_back(Where(path, 0, message));
  };
  if (mesh.triangles.empty()) throw InputError(Where(path, 0, "the mesh has no triangles"));
  for (const auto& v : mesh.vertices)
    if (!v.allFinite()) throw InputError(Where(path, 0, "non-finite vertex coordinate"));
  // The extent (and with it the weld distance) of the vertices the triangles use: one stray
  // vertex far away made the weld distance so large that it merged the whole part.
  std::vector<char> used(mesh.vertices.size(), 0);
  for (const auto& t : mesh.triangles)
    for (const auto i : t)
      if (i < used.size()) used[i] = 1;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  std::size_t unused = 0;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!used[i]) {
      ++unused;
      continue;
    }
    lo = lo.cwiseMin(mesh.vertices[i]);
    hi = hi.cwiseMax(mesh.vertices[i]);
  }
  if (unused > 0) note(std::to_string(unused) + " vertices that no triangle uses were ignored");
  const double diameter = (hi - lo).norm();
  if (!(diameter > 0) || !std::isfinite(diameter)) {
    throw InputError(Where(path, 0, "all vertices coincide (the model has no extent)"));
  }

  // 1. Weld on a grid of weld-distance cells.
  const double weld = kWeldRel * diameter;
  std::unordered_map<std::array<std::int64_t, 3>, std::vector<std::uint32_t>, CellHash> grid;
  std::vector<std::uint32_t> rep(mesh.vertices.size());
  std::vector<Eigen::Vector3d> welded;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!used[i]) continue;  // no triangle refers to it (rep[i] stays unread)
    const Eigen::Vector3d& p = mesh.vertices[i];
    std::array<std::int64_t, 3> cell;
    for (int c = 0; c < 3; ++c)
      cell[c] = static_cast<std::int64_t>(std::floor((p[c] - lo[c]) / weld));
    std::int64_t found = -1;
    for (int dx = -1; dx <= 1 && found < 0; ++dx) {
      for (int dy = -1; dy <= 1 && found < 0; ++dy) {
        for (int dz = -1; dz <= 1 && found < 0; ++dz) {
          const auto it = grid.find({cell[0] + dx, cell[1] + dy, cell[2] + dz});
          if (it == grid.end()) continue;
          for (const auto j : it->second) {
            if ((welded[j] - p).norm() <= weld) {
              found = j;
              break;
            }
          }
        }
      }
    }
    if (found < 0) {
      found = static_cast<std::int64_t>(welded.size());
      welded.push_back(p);
      grid[cell].push_back(static_cast<std::uint32_t>(found));
    }
    rep[i] = static_cast<std::uint32_t>(found);
  }

  // 2. Triangles on welded vertices; drop degenerate and duplicate ones.
  const double min_area2 = 1e-12 * diameter * diameter;
  std::vector<std::array<std::uint32_t, 3>> tris;
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> areas;
  std::unordered_set<std::array<std::uint32_t, 3>, TripleHash> seen;
  std::size_t degenerate = 0, duplicate = 0;
  for (const auto& t : mesh.triangles) {
    const std::array<std::uint32_t, 3> v = {rep[t[0]], rep[t[1]], rep[t[2]]};
    const Eigen::Vector3d n = (welded[v[1]] - welded[v[0]]).cross(welded[v[2]] - welded[v[0]]);
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2] || !(n.norm() > min_area2)) {
      ++degenerate;
      continue;
    }
    std::array<std::uint32_t, 3> key = v;
    std::sort(key.begin(), key.end());
    if (!seen.insert(key).second) {
      ++duplicate;
      continue;
    }
    tris.push_back(v);
    normals.push_back(n.normalized());
    areas.push_back(0.5 * n.norm());
  }
  if (degenerate > 0) note(std::to_string(degenerate) + " degenerate triangle(s) dropped");
  if (duplicate > 0) note(std::to_string(duplicate) + " duplicate triangle(s) dropped");
  if (tris.empty()) throw InputError(Where(path, 0, "the mesh has no triangle with an area"));

  // 3. Edges with their triangles and dihedral angles.
  std::unordered_map<std::uint64_t, std::uint32_t> edge_index;
  std::vector<EdgeRec> edges;
  std::vector<std::array<std::uint32_t, 3>> tri_edges(tris.size());
  for (std::size_t t = 0; t < tris.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tris[t][k], b = tris[t][(k + 1) % 3], c = tris[t][(k + 2) % 3];
      const auto [it, inserted] =
          edge_index.emplace(PairKey(a, b), static_cast<std::uint32_t>(edges.size()));
      if (inserted) {
        EdgeRec e;
        e.a = a;
        e.b = b;
        edges.push_back(e);
      }
      EdgeRec& e = edges[it->second];
      if (e.count < 2) {
        e.tri[e.count] = static_cast<std::uint32_t>(t);
        e.third[e.count] = c;
      }
      ++e.count;
      tri_edges[t][k] = it->second;
    }
  }
  for (auto& e : edges) {
    if (e.count != 2) continue;
    const Eigen::Vector3d A = welded[e.a];
    const Eigen::Vector3d dir = (welded[e.b] - A).normalized();
    Eigen::Vector3d d[2];
    for (int i = 0; i < 2; ++i) {
      const Eigen::Vector3d v = welded[e.third[i]] - A;
      d[i] = (v - dir * v.dot(dir)).normalized();
    }
    e.bend_deg = std::atan2(d[0].cross(d[1]).norm(), -d[0].dot(d[1])) * 180.0 / std::numbers::pi;
  }

  // 4. Faces: grow coplanar regions from the largest triangles (their normals are the most
  // accurate), across manifold edges only.
  const double cos_coplanar = std::cos(kCoplanarDeg * std::numbers::pi / 180.0);
  const double plane_dist = kCoplanarDistRel * diameter;
  std::vector<std::uint32_t> order(tris.size());
  for (std::size_t t = 0; t < tris.size(); ++t)
    order[t] = static_cast<std::uint32_t>(t);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t x, std::uint32_t y) { return areas[x] > areas[y]; });
  std::vector<std::int32_t> face_of(tris.size(), -1);
  Wireframe w;
  std::vector<std::uint32_t> queue;
  for (const auto seed : order) {
    if (face_of[seed] >= 0) continue;
    const auto f = static_cast<std::int32_t>(w.faces.size());
    const Eigen::Vector3d n = normals[seed];
    const double offset = n.dot(welded[tris[seed][0]]);
    WireFace face;
    queue.assign(1, seed);
    face_of[seed] = f;
    while (!queue.empty()) {
      const std::uint32_t t = queue.back();
      queue.pop_back();
      std::array<std::uint32_t, 3> v = tris[t];
      if (normals[t].dot(n) < 0) std::swap(v[1], v[2]);  // wind the face consistently
      face.triangles.push_back(v);
      for (int k = 0; k < 3; ++k) {
        const EdgeRec& e = edges[tri_edges[t][k]];
        if (e.count != 2 || e.bend_deg >= kCoplanarDeg) continue;
        const std::uint32_t other = e.tri[0] == t ? e.tri[1] : e.tri[0];
        if (face_of[other] >= 0 || std::abs(normals[other].dot(n)) < cos_coplanar) continue;
        bool near_plane = true;
        for (const auto i : tris[other]) {
          near_plane = near_plane && std::abs(n.dot(welded[i]) - offset) <= plane_dist;
        }
        if (!near_plane) continue;
        face_of[other] = f;
        queue.push_back(other);
      }
    }
    w.faces.push_back(std::move(face));
  }

  // 5. Edges seen as lines; vertices compacted to those the triangles use.
  std::vector<std::int64_t> compact(welded.size(), -1);
  for (const auto& t : tris) {
    for (const auto i : t) {
      if (compact[i] < 0) {
        compact[i] = static_cast<std::int64_t>(w.vertices.size());
        w.vertices.push_back(welded[i]);
      }
    }
  }
  std::size_t non_manifold = 0;
  for (const auto& e : edges) {
    bool keep = false;
    if (e.count == 1) {
      keep = true;
    } else if (e.count == 2) {
      keep = face_of[e.tri[0]] != face_of[e.tri[1]] && e.bend_deg > options.crease_angle_deg;
    } else {
      keep = true;
      ++non_manifold;
    }
    if (!keep) continue;
    w.edges.push_back({static_cast<std::uint32_t>(compact[e.a]),
                       static_cast<std::uint32_t>(compact[e.b]), kNoFace, kNoFace, 0, ""});
  }
  if (non_manifold > 0) {
    note(std::to_string(non_manifold) + " edge(s) shared by more than two triangles kept as edges");
  }
  for (auto& face : w.faces) {
    for (auto& t : face.triangles) {
      for (auto& i : t)
        i = static_cast<std::uint32_t>(compact[i]);
    }
  }
  w.add_boundary_edges = false;
  std::string error;
  if (!w.Finalize(&error, kPlanarityRel * diameter)) {
    throw InputError(Where(path, 0, "cannot build a wireframe from the mesh: " + error));
  }
  return w;
}

}  // namespace tribors::tools::cad
