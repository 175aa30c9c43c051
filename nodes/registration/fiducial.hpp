// nodes/registration/fiducial.hpp — fiducial-based correction of a registration: refines the
// rigid pose behind a C-arm Projection so that known 3-D fiducials (mm) land on their observed
// pixels (OpenCV solvePnP, Levenberg-Marquardt from the current pose).
//
// The projection must be a pinhole projection whose intrinsics are its own fields (focal length
// SID / pixel spacing, principal point) applied to a rigid motion of its source frame — which is
// what carm_projection() composed with rigid transforms gives. The image is the detector-side
// view (a mirror image of the source-side camera, see carm.hpp); the mirror is undone before
// OpenCV sees the points, so OpenCV always works with a proper rotation.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/types/geometry.hpp"

namespace cathflow::registration {

struct FiducialFit {
  Projection corrected;      // = compose(correction, input projection)
  Transform correction;      // rigid, frame -> same frame, applied before the input projection
  double rms_before_px = 0;  // reprojection error of the input projection
  double rms_after_px = 0;   // ... of the corrected one
  double max_after_px = 0;
  double rms_after_mm = 0;           // rms_after_px back-projected to the isocentre plane
  double rotation_deg = 0;           // size of the correction
  double translation_mm = 0;         // how far the correction moves the fiducials' centroid
  std::vector<double> residuals_px;  // per fiducial, after
};

/// Refines `p` from fiducials `points` (in p.from, mm) seen at `pixels`. Throws
/// std::invalid_argument when there are fewer than 4 fiducials, the sizes differ, the points are
/// (nearly) collinear, a point lies behind the source, or `p` is not a C-arm pinhole projection;
/// std::runtime_error when OpenCV fails to converge.
FiducialFit refine_with_fiducials(const Projection& p, const std::vector<Vec3>& points,
                                  const std::vector<std::array<double, 2>>& pixels);

/// Root-mean-square reprojection error of `p` over the fiducials, in pixels.
double rms_reprojection_px(const Projection& p, const std::vector<Vec3>& points,
                           const std::vector<std::array<double, 2>>& pixels);

}  // namespace cathflow::registration
