#include "core/model/model_view.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "core/geometry/pose.hpp"
#include "core/util/crc32.hpp"
#include "core/util/printable.hpp"

namespace tribors::model {
namespace {

constexpr std::uint32_t kNumKinds = 12;

const char* KindName(std::uint32_t kind) {
  static const char* const kNames[kNumKinds + 1] = {
      "?",      "objects",      "vertices", "edges",      "faces",    "face_vertices", "triangles",
      "camera", "view_classes", "triplets", "edge_stats", "metadata", "view_members"};
  return kind <= kNumKinds ? kNames[kind] : "?";
}

std::uint32_t RecordSize(std::uint32_t kind) {
  switch (static_cast<SectionKind>(kind)) {
    case SectionKind::kObjects:
      return sizeof(ObjectRecord);
    case SectionKind::kVertices:
      return sizeof(VertexRecord);
    case SectionKind::kEdges:
      return sizeof(EdgeRecord);
    case SectionKind::kFaces:
      return sizeof(FaceRecord);
    case SectionKind::kFaceVertices:
      return sizeof(std::uint32_t);
    case SectionKind::kTriangles:
      return sizeof(TriangleRecord);
    case SectionKind::kCamera:
      return sizeof(CameraRecord);
    case SectionKind::kViewClasses:
      return sizeof(ViewClassRecord);
    case SectionKind::kTriplets:
      return sizeof(TripletRecord);
    case SectionKind::kEdgeStats:
      return sizeof(EdgeStatRecord);
    case SectionKind::kMetadata:
      return 1;
    case SectionKind::kViewMembers:
      return sizeof(ViewMemberRecord);
  }
  return 0;
}

bool Fail(std::string* error, const std::string& what) {
  if (error) *error = what;
  return false;
}

std::string Rec(const char* section, std::size_t i) {
  return std::string(section) + "[" + std::to_string(i) + "]";
}

/// The depth in the camera of the middle of `vertices`' bounding box, seen from the class
/// centre's pose (camera_from_model, rvec as OpenCV's).
double DepthOfCentre(const ViewClassRecord& vc, std::span<const VertexRecord> vertices) {
  Eigen::Vector3d lo(vertices[0].x, vertices[0].y, vertices[0].z), hi = lo;
  for (const VertexRecord& p : vertices) {
    lo = lo.cwiseMin(Eigen::Vector3d(p.x, p.y, p.z));
    hi = hi.cwiseMax(Eigen::Vector3d(p.x, p.y, p.z));
  }
  const Pose pose =
      Pose::FromRvecT({vc.rvec[0], vc.rvec[1], vc.rvec[2]}, {vc.t[0], vc.t[1], vc.t[2]});
  return pose.apply(0.5 * (lo + hi)).z();
}

bool Finite(double v) {
  return std::isfinite(v);
}

/// [begin, begin + count) within [0, limit) without overflow.
bool RangeOk(std::uint64_t begin, std::uint64_t count, std::uint64_t limit) {
  return begin <= limit && count <= limit - begin;
}

}  // namespace

std::string_view ModelView::ObjectName(std::size_t object) const {
  const ObjectRecord& o = objects_[object];
  return {o.name, strnlen(o.name, kNameBytes)};
}

bool ModelView::Open(std::span<const std::uint8_t> bytes, std::string* error) {
  *this = ModelView{};
  ModelView v;
  const std::uint64_t size = bytes.size();
  if (reinterpret_cast<std::uintptr_t>(bytes.data()) % 8 != 0)
    return Fail(error, "model buffer is not 8-byte aligned");
  if (size < sizeof(FileHeader))
    return Fail(error, "truncated: " + std::to_string(size) + " bytes, smaller than the header");
  const auto* h = reinterpret_cast<const FileHeader*>(bytes.data());
  if (std::memcmp(h->magic, kMagic, sizeof(kMagic)) != 0)
    return Fail(error, "not a tribors model file (bad magic)");
  if (h->version != kFormatVersion)
    return Fail(error, "unsupported model format version " + std::to_string(h->version) +
                           " (this build reads version " + std::to_string(kFormatVersion) + ")");
  if (h->header_size != sizeof(FileHeader))
    return Fail(error, "header_size " + std::to_string(h->header_size) + ", expected " +
                           std::to_string(sizeof(FileHeader)));
  if (h->file_size != size)
    return Fail(error, "file_size field says " + std::to_string(h->file_size) +
                           " bytes, file has " + std::to_string(size) + " (truncated or padded)");
  if (h->flags != 0)
    return Fail(error, "header flags " + std::to_string(h->flags) + ", expected 0");
  for (std::uint8_t b : h->reserved)
    if (b != 0) return Fail(error, "header reserved bytes are not zero");
  if (h->section_count == 0 || h->section_count > kMaxSections)
    return Fail(error, "section_count " + std::to_string(h->section_count) + ", expected 1.." +
                           std::to_string(kMaxSections));
  const std::uint64_t table_end =
      sizeof(FileHeader) + std::uint64_t{h->section_count} * sizeof(SectionEntry);
  if (table_end > size)
    return Fail(error, "truncated: section table runs past the end of the file");
  const std::uint32_t crc = Crc32(bytes.data() + sizeof(FileHeader), size - sizeof(FileHeader));
  if (crc != h->payload_crc32) return Fail(error, "CRC mismatch: the file is corrupted");

  const auto* table = reinterpret_cast<const SectionEntry*>(bytes.data() + sizeof(FileHeader));
  const SectionEntry* found[kNumKinds + 1] = {};
  std::uint64_t previous_end = table_end;
  for (std::uint32_t i = 0; i < h->section_count; ++i) {
    const SectionEntry& s = table[i];
    if (s.kind == 0 || s.kind > kNumKinds)
      return Fail(error,
                  "section " + std::to_string(i) + ": unknown kind " + std::to_string(s.kind));
    const char* name = KindName(s.kind);
    if (found[s.kind]) return Fail(error, std::string("section ") + name + " appears twice");
    if (s.record_size != RecordSize(s.kind))
      return Fail(error, std::string("section ") + name + ": record size " +
                             std::to_string(s.record_size) + ", expected " +
                             std::to_string(RecordSize(s.kind)));
    if (s.reserved != 0)
      return Fail(error, std::string("section ") + name + ": reserved field not 0");
    if (s.offset % 8 != 0)
      return Fail(error, std::string("section ") + name + ": offset not 8-aligned");
    if (s.offset < previous_end)
      return Fail(error, std::string("section ") + name + ": overlaps the previous section");
    if (s.count > (size - std::min(size, s.offset)) / s.record_size)
      return Fail(error, std::string("section ") + name + ": " + std::to_string(s.count) +
                             " records run past the end of the file");
    previous_end = s.offset + s.count * s.record_size;
    found[s.kind] = &s;
  }
  for (std::uint32_t k = 1; k <= kNumKinds; ++k)
    if (!found[k]) return Fail(error, std::string("section ") + KindName(k) + " is missing");
  // The writer pads each section to 8 bytes and nothing follows the last one.
  if (size - previous_end >= 8)
    return Fail(error, std::to_string(size - previous_end) +
                           " bytes after the last section (expected none)");

  auto span_of = [&](SectionKind k, auto* tag) {
    using T = std::remove_pointer_t<decltype(tag)>;
    const SectionEntry* s = found[static_cast<std::uint32_t>(k)];
    return std::span<const T>(reinterpret_cast<const T*>(bytes.data() + s->offset), s->count);
  };
  v.header_ = h;
  v.objects_ = span_of(SectionKind::kObjects, static_cast<ObjectRecord*>(nullptr));
  v.vertices_ = span_of(SectionKind::kVertices, static_cast<VertexRecord*>(nullptr));
  v.edges_ = span_of(SectionKind::kEdges, static_cast<EdgeRecord*>(nullptr));
  v.faces_ = span_of(SectionKind::kFaces, static_cast<FaceRecord*>(nullptr));
  v.face_vertices_ = span_of(SectionKind::kFaceVertices, static_cast<std::uint32_t*>(nullptr));
  v.triangles_ = span_of(SectionKind::kTriangles, static_cast<TriangleRecord*>(nullptr));
  v.view_classes_ = span_of(SectionKind::kViewClasses, static_cast<ViewClassRecord*>(nullptr));
  v.triplets_ = span_of(SectionKind::kTriplets, static_cast<TripletRecord*>(nullptr));
  v.edge_stats_ = span_of(SectionKind::kEdgeStats, static_cast<EdgeStatRecord*>(nullptr));
  v.view_members_ = span_of(SectionKind::kViewMembers, static_cast<ViewMemberRecord*>(nullptr));
  const SectionEntry* cam = found[static_cast<std::uint32_t>(SectionKind::kCamera)];
  if (cam->count != 1) return Fail(error, "section camera: expected exactly 1 record");
  v.camera_ = reinterpret_cast<const CameraRecord*>(bytes.data() + cam->offset);
  const SectionEntry* meta = found[static_cast<std::uint32_t>(SectionKind::kMetadata)];
  v.metadata_ =
      std::string_view(reinterpret_cast<const char*>(bytes.data() + meta->offset), meta->count);
  // The tools write it as JSON text; bytes that are not UTF-8 made every JSON writer that copies
  // it (refine, model info --json) fail after the work.
  if (!IsValidUtf8(v.metadata_)) return Fail(error, "section metadata: not UTF-8 text");

  // Camera.
  const CameraRecord& c = *v.camera_;
  if (c.width == 0 || c.height == 0 || c.width > 65535 || c.height > 65535)
    return Fail(error, "camera: image size must be 1..65535 pixels");
  for (double x :
       {c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.p1, c.p2, c.k3, c.min_distance, c.max_distance,
        c.azimuth_min, c.azimuth_max, c.elevation_min, c.elevation_max, c.roll_min, c.roll_max})
    if (!Finite(x)) return Fail(error, "camera: non-finite value");
  if (!(c.fx > 0 && c.fy > 0)) return Fail(error, "camera: focal lengths must be > 0");
  // Finite but no camera's or no training's (a CRC-sealed file says what it likes): the bounds of
  // tribors' calibrations and of `train`'s view options.
  const double side = std::max(c.width, c.height);
  if (!(c.fx >= 1 && c.fy >= 1 && c.fx <= 100 * side && c.fy <= 100 * side))
    return Fail(error, "camera: focal lengths must be 1 .. 100 x the image's larger side");
  if (!(c.min_distance > 0 && c.min_distance <= c.max_distance))
    return Fail(error, "camera: distance range must satisfy 0 < min <= max");
  if (!(c.max_distance <= 1e6)) return Fail(error, "camera: distance range beyond 1e6");
  if (!(c.azimuth_min <= c.azimuth_max && c.azimuth_min >= -720 && c.azimuth_max <= 720) ||
      !(c.elevation_min <= c.elevation_max && c.elevation_min >= -90 && c.elevation_max <= 90) ||
      !(c.roll_min <= c.roll_max && c.roll_min >= -720 && c.roll_max <= 720))
    return Fail(error,
                "camera: view ranges must be min <= max (azimuth and roll within +-720 deg, "
                "elevation within +-90 deg)");

  if (v.objects_.empty()) return Fail(error, "section objects: no object");
  // Objects tile the global arrays in order.
  std::uint64_t nv = 0, ne = 0, nf = 0, nt = 0, nc = 0;
  for (std::size_t i = 0; i < v.objects_.size(); ++i) {
    const ObjectRecord& o = v.objects_[i];
    const std::string r = Rec("objects", i);
    if (strnlen(o.name, kNameBytes) == kNameBytes)
      return Fail(error, r + ": name is not NUL-terminated");
    if (const std::string_view name(o.name); !IsValidUtf8(name) || FirstControl(name) != name.npos)
      return Fail(error, r + ": name is not printable UTF-8 text");
    if (o.reserved != 0 || o.symmetry > 1) return Fail(error, r + ": bad symmetry/reserved field");
    if (o.vertex_begin != nv || o.edge_begin != ne || o.face_begin != nf ||
        o.triangle_begin != nt || o.view_class_begin != nc)
      return Fail(error, r + ": ranges do not follow the previous object");
    nv += o.vertex_count;
    ne += o.edge_count;
    nf += o.face_count;
    nt += o.triangle_count;
    nc += o.view_class_count;
    if (o.vertex_count < 2 || o.edge_count == 0)
      return Fail(error, r + ": needs vertices and edges");
    if (o.view_class_count == 0) return Fail(error, r + ": has no view class");
  }
  if (nv != v.vertices_.size() || ne != v.edges_.size() || nf != v.faces_.size() ||
      nt != v.triangles_.size() || nc != v.view_classes_.size())
    return Fail(error,
                "objects: ranges do not cover the vertex/edge/face/triangle/view class sections");

  for (std::size_t i = 0; i < v.vertices_.size(); ++i) {
    const VertexRecord& p = v.vertices_[i];
    if (!Finite(p.x) || !Finite(p.y) || !Finite(p.z))
      return Fail(error, Rec("vertices", i) + ": not finite");
    // Metres by convention: a part beyond 1e6 (the distance range's bound) is no part.
    if (!(std::abs(p.x) <= 1e6 && std::abs(p.y) <= 1e6 && std::abs(p.z) <= 1e6))
      return Fail(error, Rec("vertices", i) + ": coordinate beyond 1e6");
  }
  std::uint64_t face_vertex_cursor = 0, triplet_cursor = 0, stat_cursor = 0;
  for (std::size_t oi = 0; oi < v.objects_.size(); ++oi) {
    const ObjectRecord& o = v.objects_[oi];
    for (std::uint32_t k = 0; k < o.edge_count; ++k) {
      const EdgeRecord& e = v.edges_[o.edge_begin + k];
      const std::string r = Rec("edges", o.edge_begin + k);
      if (e.a >= o.vertex_count || e.b >= o.vertex_count || e.a == e.b)
        return Fail(error, r + ": vertex index out of range or repeated");
      const VertexRecord& va = v.vertices_[o.vertex_begin + e.a];
      const VertexRecord& vb = v.vertices_[o.vertex_begin + e.b];
      if (va.x == vb.x && va.y == vb.y && va.z == vb.z)
        return Fail(error, r + ": zero length (its vertices coincide)");
      for (std::int32_t f : {e.face0, e.face1})
        if (f < -1 || f >= static_cast<std::int64_t>(o.face_count))
          return Fail(error, r + ": face index out of range");
    }
    for (std::uint32_t k = 0; k < o.face_count; ++k) {
      const FaceRecord& f = v.faces_[o.face_begin + k];
      const std::string r = Rec("faces", o.face_begin + k);
      if (f.first != face_vertex_cursor || f.count < 3 ||
          !RangeOk(f.first, f.count, v.face_vertices_.size()))
        return Fail(error, r + ": bad face-vertex range");
      face_vertex_cursor += f.count;
      for (std::uint32_t j = 0; j < f.count; ++j)
        if (v.face_vertices_[f.first + j] >= o.vertex_count)
          return Fail(error, r + ": vertex index out of range");
    }
    for (std::uint32_t k = 0; k < o.triangle_count; ++k) {
      const TriangleRecord& t = v.triangles_[o.triangle_begin + k];
      if (t.v[0] >= o.vertex_count || t.v[1] >= o.vertex_count || t.v[2] >= o.vertex_count ||
          t.face >= o.face_count)
        return Fail(error, Rec("triangles", o.triangle_begin + k) + ": index out of range");
    }
    for (std::uint32_t k = 0; k < o.view_class_count; ++k) {
      const std::size_t ci = o.view_class_begin + k;
      const ViewClassRecord& vc = v.view_classes_[ci];
      const std::string r = Rec("view_classes", ci);
      if (vc.object != oi) return Fail(error, r + ": object index does not match its object");
      if (!(vc.prior >= 0.0f && vc.prior <= 1.0f) || !std::isfinite(vc.spread_deg) ||
          !(vc.spread_deg >= 0.0f))
        return Fail(error, r + ": prior must be in [0, 1] and spread >= 0");
      for (double x : {vc.rvec[0], vc.rvec[1], vc.rvec[2], vc.t[0], vc.t[1], vc.t[2]})
        if (!Finite(x)) return Fail(error, r + ": pose not finite");
      // The writer stores rotations of at most pi, and the class centre's view puts the part
      // in front of the camera (1e300 as an angle gave a NaN rotation, a negative depth a class
      // no frame could match: every frame a reject, without a word).
      const double angle =
          std::sqrt(vc.rvec[0] * vc.rvec[0] + vc.rvec[1] * vc.rvec[1] + vc.rvec[2] * vc.rvec[2]);
      if (!(angle <= 4 * std::numbers::pi) || !(std::abs(vc.t[0]) <= 1e6) ||
          !(std::abs(vc.t[1]) <= 1e6) || !(std::abs(vc.t[2]) <= 1e6))
        return Fail(error, r + ": pose out of range (rotation above 4 pi or translation "
                               "beyond 1e6)");
      if (!(DepthOfCentre(vc, v.vertices_.subspan(o.vertex_begin, o.vertex_count)) > 0))
        return Fail(error, r + ": the part lies behind the camera in the class's view");
      // Thresholds a verifier can meet: a negative residual limit or an explained share above
      // 1 made the class accept nothing, without a word.
      if (!(vc.accept_min_matched >= 0 && vc.accept_min_matched <= 10000) ||
          !(vc.accept_min_explained >= 0 && vc.accept_min_explained <= 1) ||
          !(vc.accept_max_residual_px >= 0 && vc.accept_max_residual_px <= 1000) ||
          vc.reserved != 0)
        return Fail(error, r + ": bad verifier thresholds (matched 0..10000, explained 0..1, "
                               "residual 0..1000 px) or reserved field");
      if (vc.triplet_begin != triplet_cursor ||
          !RangeOk(vc.triplet_begin, vc.triplet_count, v.triplets_.size()))
        return Fail(error, r + ": triplet range does not follow the previous class");
      triplet_cursor += vc.triplet_count;
      if (vc.edge_stat_begin != stat_cursor ||
          !RangeOk(vc.edge_stat_begin, vc.edge_stat_count, v.edge_stats_.size()))
        return Fail(error, r + ": edge statistics range does not follow the previous class");
      stat_cursor += vc.edge_stat_count;
      for (std::uint32_t j = 0; j < vc.triplet_count; ++j) {
        const TripletRecord& t = v.triplets_[vc.triplet_begin + j];
        const std::string tr = Rec("triplets", vc.triplet_begin + j);
        for (std::uint32_t e : t.edge)
          if (e >= o.edge_count) return Fail(error, tr + ": edge index out of range");
        if (t.edge[0] == t.edge[1] || t.edge[0] == t.edge[2] || t.edge[1] == t.edge[2])
          return Fail(error, tr + ": repeated edge");
        for (int p = 0; p < 8; ++p)
          if (!std::isfinite(t.mu[p]) || !std::isfinite(t.sigma[p]) || !(t.sigma[p] >= 1e-4f))
            return Fail(error, tr + ": mu must be finite and sigma >= 1e-4 (training floors "
                                    "it at 0.01)");
        for (float a : t.mu_abs)
          if (!std::isfinite(a) || !(a >= 0.0f)) return Fail(error, tr + ": bad absolute means");
        if (!(t.p_t >= 0.0f && t.p_t <= 1.0f) || !std::isfinite(t.distinctiveness) ||
            t.reserved != 0)
          return Fail(error, tr + ": p_T must be in [0, 1]");
      }
      for (std::uint32_t j = 0; j < vc.edge_stat_count; ++j) {
        const EdgeStatRecord& s = v.edge_stats_[vc.edge_stat_begin + j];
        if (s.edge >= o.edge_count || !(s.detection_rate >= 0.0f && s.detection_rate <= 1.0f))
          return Fail(error, Rec("edge_stats", vc.edge_stat_begin + j) + ": bad edge or rate");
      }
    }
  }
  // View members: view_count records per class, class by class.
  std::uint64_t member_cursor = 0;
  for (std::size_t ci = 0; ci < v.view_classes_.size(); ++ci) {
    const std::uint32_t count = v.view_classes_[ci].view_count;
    if (!RangeOk(member_cursor, count, v.view_members_.size()))
      return Fail(error, Rec("view_classes", ci) + ": more view members than the section holds");
    for (std::uint32_t j = 0; j < count; ++j) {
      const ViewMemberRecord& m = v.view_members_[member_cursor + j];
      if (m.view_class != ci || !std::isfinite(m.azimuth_deg) || !(m.elevation_deg >= -90.0f) ||
          !(m.elevation_deg <= 90.0f) || m.reserved != 0)
        return Fail(error,
                    Rec("view_members", member_cursor + j) + ": bad class index or direction");
    }
    member_cursor += count;
  }
  if (member_cursor != v.view_members_.size())
    return Fail(error, "view_members: records not covered by the view classes");
  if (face_vertex_cursor != v.face_vertices_.size() || triplet_cursor != v.triplets_.size() ||
      stat_cursor != v.edge_stats_.size())
    return Fail(error, "face vertices, triplets or edge statistics not covered by their owners");
  *this = v;
  return true;
}

}  // namespace tribors::model
