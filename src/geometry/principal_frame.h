// Pose normalization for view-based descriptors: the principal axes of a shape's surface
// samples (continuous PCA, Vranic 2004; PANORAMA, Papadakis et al. 2010, section 3.1). The
// samples are area-uniform (sampling/sample_surface), so their covariance is the surface's
// area-weighted covariance: a polygon soup's duplicated, split or flipped faces do not move
// it, unlike a PCA over vertices. Axis signs (and the order of nearly equal axes) are not
// determined by PCA; descriptors built on the frame are made invariant to them.
#pragma once

#include <Eigen/Core>

#include "core/mesh.h"

namespace inspire {

struct PrincipalFrame {
  Vec3 centre = Vec3::Zero();                  // mean of the points
  Eigen::Matrix3f axes = Eigen::Matrix3f::Identity();  // columns: unit axes, largest variance
                                               // first, right-handed (det +1)
  Vec3 variances = Vec3::Zero();               // variance along each axis, descending
  float mean_distance = 0;                     // mean distance of the points from the centre
};

// The principal frame of points P (N by 3). Throws InputError when N < 1 or a point is not
// finite. Points all at one place give the identity axes and mean_distance 0.
PrincipalFrame principal_frame(const MatX3f& P);

}  // namespace inspire
