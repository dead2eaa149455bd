#pragma once
/// A validated, read-only view of a model file's bytes (for example an mmap of a .trbm file).
///
/// Open() checks everything before anything is used: magic, version, header and record sizes,
/// the section table (kinds, alignment, bounds, overlaps), the CRC-32 of the payload, and every
/// index and range inside every record. After a successful Open() all accessors are plain array
/// reads into the caller's bytes, with no parsing and no allocation; the bytes must outlive the
/// view. A failed Open() leaves the view empty and names what is wrong.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "core/model/model_format.hpp"

namespace tribors::model {

class ModelView {
 public:
  /// `bytes` must be 8-byte aligned (mmap and std::vector<uint64_t> storage both are).
  bool Open(std::span<const std::uint8_t> bytes, std::string* error);
  [[nodiscard]] bool is_open() const { return header_ != nullptr; }

  [[nodiscard]] const FileHeader& header() const { return *header_; }
  [[nodiscard]] std::span<const ObjectRecord> objects() const { return objects_; }
  [[nodiscard]] std::span<const VertexRecord> vertices() const { return vertices_; }
  [[nodiscard]] std::span<const EdgeRecord> edges() const { return edges_; }
  [[nodiscard]] std::span<const FaceRecord> faces() const { return faces_; }
  [[nodiscard]] std::span<const std::uint32_t> face_vertices() const { return face_vertices_; }
  [[nodiscard]] std::span<const TriangleRecord> triangles() const { return triangles_; }
  [[nodiscard]] const CameraRecord& camera() const { return *camera_; }
  [[nodiscard]] std::span<const ViewClassRecord> view_classes() const { return view_classes_; }
  [[nodiscard]] std::span<const TripletRecord> triplets() const { return triplets_; }
  [[nodiscard]] std::span<const EdgeStatRecord> edge_stats() const { return edge_stats_; }
  [[nodiscard]] std::string_view metadata() const { return metadata_; }
  [[nodiscard]] std::span<const ViewMemberRecord> view_members() const { return view_members_; }

  /// The object's name (up to its first NUL).
  [[nodiscard]] std::string_view ObjectName(std::size_t object) const;

 private:
  const FileHeader* header_ = nullptr;
  std::span<const ObjectRecord> objects_;
  std::span<const VertexRecord> vertices_;
  std::span<const EdgeRecord> edges_;
  std::span<const FaceRecord> faces_;
  std::span<const std::uint32_t> face_vertices_;
  std::span<const TriangleRecord> triangles_;
  const CameraRecord* camera_ = nullptr;
  std::span<const ViewClassRecord> view_classes_;
  std::span<const TripletRecord> triplets_;
  std::span<const EdgeStatRecord> edge_stats_;
  std::string_view metadata_;
  std::span<const ViewMemberRecord> view_members_;
};

}  // namespace tribors::model
