#include "core/model/model_wireframe.hpp"

namespace tribors::model {

Wireframe ToWireframe(const ModelView& m, std::size_t object) {
  const ObjectRecord& o = m.objects()[object];
  Wireframe w;
  w.name = std::string(m.ObjectName(object));
  w.add_boundary_edges = false;
  for (std::uint32_t i = 0; i < o.vertex_count; ++i) {
    const VertexRecord& v = m.vertices()[o.vertex_begin + i];
    w.vertices.emplace_back(v.x, v.y, v.z);
  }
  for (std::uint32_t i = 0; i < o.edge_count; ++i) {
    const EdgeRecord& e = m.edges()[o.edge_begin + i];
    WireEdge we;
    we.a = e.a;
    we.b = e.b;
    we.face0 = e.face0;
    we.face1 = e.face1;
    w.edges.push_back(we);
  }
  for (std::uint32_t i = 0; i < o.face_count; ++i) {
    const FaceRecord& f = m.faces()[o.face_begin + i];
    WireFace wf;
    wf.vertices.assign(m.face_vertices().begin() + f.first,
                       m.face_vertices().begin() + f.first + f.count);
    w.faces.push_back(std::move(wf));
  }
  for (std::uint32_t i = 0; i < o.triangle_count; ++i) {
    const TriangleRecord& t = m.triangles()[o.triangle_begin + i];
    w.triangles.push_back({{t.v[0], t.v[1], t.v[2]}, t.face});
  }
  return w;
}

}  // namespace tribors::model
