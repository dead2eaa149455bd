#pragma once
/// Builds the bytes of a model file from owned records (the training side; allocates freely).

#include <cstdint>
#include <string>
#include <vector>

#include "core/model/model_format.hpp"
#include "core/model/model_view.hpp"

namespace tribors::model {

/// Everything a model file holds, as plain arrays in file order. Ranges inside the records
/// (object -> vertices/edges/..., view class -> triplets/edge stats) must tile their arrays in
/// order; Serialize() does not fix them, the loader rejects them.
struct ModelData {
  std::vector<ObjectRecord> objects;
  std::vector<VertexRecord> vertices;
  std::vector<EdgeRecord> edges;
  std::vector<FaceRecord> faces;
  std::vector<std::uint32_t> face_vertices;
  std::vector<TriangleRecord> triangles;
  CameraRecord camera{};
  std::vector<ViewClassRecord> view_classes;
  std::vector<TripletRecord> triplets;
  std::vector<EdgeStatRecord> edge_stats;
  std::string metadata;  ///< JSON text
  std::vector<ViewMemberRecord> view_members;
};

/// The file's bytes, as 64-bit words so that the buffer is 8-byte aligned for ModelView; the
/// byte length is `size_bytes` (the last word is zero-padded).
struct SerializedModel {
  std::vector<std::uint64_t> words;
  std::size_t size_bytes = 0;
  [[nodiscard]] const std::uint8_t* data() const {
    return reinterpret_cast<const std::uint8_t*>(words.data());
  }
};

SerializedModel Serialize(const ModelData& data);

/// Every record of an open view, copied into owned arrays (to change a model and write it
/// again, e.g. `tribors refine`). For a file written by Serialize(), Serialize(ToModelData(view))
/// reproduces its bytes exactly.
ModelData ToModelData(const ModelView& view);

/// Sets an object's name (truncated to kNameBytes - 1 bytes, NUL-padded).
void SetName(ObjectRecord* object, const std::string& name);

}  // namespace tribors::model
