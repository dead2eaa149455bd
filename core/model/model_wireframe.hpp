#pragma once
/// The wireframe of one object of a validated model file (allocates; call at start-up).

#include <cstddef>

#include "core/model/model_view.hpp"
#include "core/wireframe/wireframe.hpp"

namespace tribors::model {

/// Vertices, edges (with face adjacency), faces and triangles of `object`, as stored.
Wireframe ToWireframe(const ModelView& model, std::size_t object);

}  // namespace tribors::model
