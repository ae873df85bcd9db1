// Normalization of a shape to the unit cube, keeping the transform so results can be exported
// back in the user's units.
#pragma once

#include "core/mesh.h"

namespace inspire {

// The similarity that maps the mesh's bounding box into the unit cube [0,1]^3: uniform scale
// so the longest side has length 1, centred in the cube. The box is that of the vertices the
// faces use (all vertices when there are no faces): a file's stray vertices, or those of a part
// cut out of the mesh, are not the shape. A mesh with a zero-size bounding box gets scale 1.
// Precondition: V has no NaN and F indexes V (load_mesh guarantees both).
Similarity unit_cube_transform(const Mesh& mesh);

// Applies `t` to every vertex of `mesh` in place.
void apply_transform(Mesh& mesh, const Similarity& t);

// Convenience: computes unit_cube_transform, applies it, returns it.
Similarity normalize_to_unit_cube(Mesh& mesh);

}  // namespace inspire
