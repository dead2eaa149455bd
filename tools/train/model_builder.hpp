#pragma once
/// Turns training results into the binary model file (core/model/model_format.hpp).

#include <string>

#include "core/geometry/camera.hpp"
#include "core/model/model_writer.hpp"
#include "core/wireframe/wireframe.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {

struct ModelProvenance {
  std::string source_path;  ///< the CAD file as given
  std::uint32_t source_crc32 = 0;
  std::uint64_t source_bytes = 0;
  std::string command_line;
};

/// One object's model. `symmetry`: 0 none, 1 cube.
model::ModelData BuildModelData(const Wireframe& model, const Camera& camera,
                                const TrainOptions& options, const TrainResult& result,
                                const ModelProvenance& provenance, std::uint32_t symmetry = 0);

/// Appends one class's triplets (ranked) and its per-edge detection rates (edges with a rate > 0)
/// to `data`, and sets the class's triplet and edge statistics ranges to them. What
/// BuildModelData does per class; `tribors refine` writes its classes the same way.
void AppendClassStatistics(const ClassStatistics& statistics, model::ModelData* data,
                           model::ViewClassRecord* view_class);

/// Writes the serialized model to `path` atomically (temporary file + rename). Throws
/// InputError when it cannot be written.
void WriteModelFile(const std::string& path, const model::ModelData& data);

/// CRC-32 and size of a file (for provenance). Throws InputError when it cannot be read.
void HashFile(const std::string& path, std::uint32_t* crc, std::uint64_t* bytes);

}  // namespace tribors::tools
