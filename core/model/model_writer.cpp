#include "core/model/model_writer.hpp"

#include <algorithm>
#include <cstring>

#include "core/util/crc32.hpp"
#include "core/util/printable.hpp"

namespace tribors::model {
namespace {

struct PendingSection {
  SectionKind kind;
  std::uint32_t record_size;
  const void* data;
  std::uint64_t count;
};

std::uint64_t Align8(std::uint64_t n) {
  return (n + 7) & ~std::uint64_t{7};
}

}  // namespace

void SetName(ObjectRecord* object, const std::string& name) {
  std::memset(object->name, 0, sizeof(object->name));
  // What the loader takes (printable UTF-8): control characters escaped, the bytes of a name
  // that is not UTF-8 (a file name in another encoding) as '?', never half a character.
  std::string text = EscapeControl(name);
  if (!IsValidUtf8(text))
    for (char& c : text)
      if (static_cast<unsigned char>(c) >= 0x80) c = '?';
  const std::string_view kept = Utf8Prefix(text, kNameBytes - 1);
  std::memcpy(object->name, kept.data(), kept.size());
}

ModelData ToModelData(const ModelView& v) {
  ModelData d;
  auto copy = [](auto span, auto* out) { out->assign(span.begin(), span.end()); };
  copy(v.objects(), &d.objects);
  copy(v.vertices(), &d.vertices);
  copy(v.edges(), &d.edges);
  copy(v.faces(), &d.faces);
  copy(v.face_vertices(), &d.face_vertices);
  copy(v.triangles(), &d.triangles);
  d.camera = v.camera();
  copy(v.view_classes(), &d.view_classes);
  copy(v.triplets(), &d.triplets);
  copy(v.edge_stats(), &d.edge_stats);
  d.metadata.assign(v.metadata().begin(), v.metadata().end());
  copy(v.view_members(), &d.view_members);
  return d;
}

SerializedModel Serialize(const ModelData& d) {
  const PendingSection sections[] = {
      {SectionKind::kObjects, sizeof(ObjectRecord), d.objects.data(), d.objects.size()},
      {SectionKind::kVertices, sizeof(VertexRecord), d.vertices.data(), d.vertices.size()},
      {SectionKind::kEdges, sizeof(EdgeRecord), d.edges.data(), d.edges.size()},
      {SectionKind::kFaces, sizeof(FaceRecord), d.faces.data(), d.faces.size()},
      {SectionKind::kFaceVertices, sizeof(std::uint32_t), d.face_vertices.data(),
       d.face_vertices.size()},
      {SectionKind::kTriangles, sizeof(TriangleRecord), d.triangles.data(), d.triangles.size()},
      {SectionKind::kCamera, sizeof(CameraRecord), &d.camera, 1},
      {SectionKind::kViewClasses, sizeof(ViewClassRecord), d.view_classes.data(),
       d.view_classes.size()},
      {SectionKind::kTriplets, sizeof(TripletRecord), d.triplets.data(), d.triplets.size()},
      {SectionKind::kEdgeStats, sizeof(EdgeStatRecord), d.edge_stats.data(), d.edge_stats.size()},
      {SectionKind::kMetadata, 1, d.metadata.data(), d.metadata.size()},
      {SectionKind::kViewMembers, sizeof(ViewMemberRecord), d.view_members.data(),
       d.view_members.size()},
  };
  constexpr std::uint32_t kCount = sizeof(sections) / sizeof(sections[0]);

  std::vector<SectionEntry> table(kCount);
  std::uint64_t offset = sizeof(FileHeader) + kCount * sizeof(SectionEntry);
  for (std::uint32_t i = 0; i < kCount; ++i) {
    table[i] = SectionEntry{static_cast<std::uint32_t>(sections[i].kind), sections[i].record_size,
                            offset, sections[i].count, 0};
    offset = Align8(offset + sections[i].count * sections[i].record_size);
  }
  const std::uint64_t file_size = offset;

  SerializedModel out;
  out.size_bytes = file_size;
  out.words.assign(file_size / 8, 0);
  auto* bytes = reinterpret_cast<std::uint8_t*>(out.words.data());
  std::memcpy(bytes + sizeof(FileHeader), table.data(), kCount * sizeof(SectionEntry));
  for (std::uint32_t i = 0; i < kCount; ++i) {
    const std::uint64_t n = sections[i].count * sections[i].record_size;
    if (n > 0) std::memcpy(bytes + table[i].offset, sections[i].data, n);
  }

  FileHeader h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  h.version = kFormatVersion;
  h.header_size = sizeof(FileHeader);
  h.file_size = file_size;
  h.section_count = kCount;
  h.payload_crc32 = Crc32(bytes + sizeof(FileHeader), file_size - sizeof(FileHeader));
  std::memcpy(bytes, &h, sizeof(h));
  return out;
}

}  // namespace tribors::model
