// nodes/registration/carm.hpp — the isocentric C-arm's projection geometry (DICOM PS3.3
// C.8.7.5, XA Positioner), as plain functions reusable by nodes, tests and benchmarks.
//
// Frame "carm": origin at the isocentre, axes those of the X-ray table, which for a head-first
// supine patient are the patient's DICOM axes (LPS): +x to the patient's left, +y posterior,
// +z toward the head.
//
// Angles (PS3.3 C.8.7.5.1.2), describing where the detector (image intensifier) is:
//  - Positioner Primary Angle (0018,1510), alpha: in the transaxial plane at the isocentre, 0 with
//    the detector perpendicular above the patient's chest (frontal/AP), +90 at the patient's
//    left (LAO), -90 at the patient's right (RAO); range -180..180.
//  - Positioner Secondary Angle (0018,1511), beta: in the sagittal plane, 0 perpendicular to the
//    chest, +90 toward the head (cranial), -90 toward the feet (caudal); range -90..90. The
//    secondary axis turns with the primary rotation.
// The unit vector from the isocentre toward the detector centre is
//   d = (sin(alpha) cos(beta), -cos(alpha) cos(beta), sin(beta)),
// the source sits at -SOD * d and the detector centre at (SID - SOD) * d.
//
// Image axes: the image is seen as the cardiologist sees it, from the detector looking at the
// patient: at AP the patient's left is on the image's right (+u = +x) and the head at the top
// (+v, down the rows = -z). Both axes turn with the C-arm: (u, v, d) = Rz(alpha) Rx(-beta)
// applied to ((1,0,0), (0,0,-1), (0,-1,0)). Note that (u, v, d) is a left-handed set (the view
// from the detector is the mirror image of the view from the source).
//
// Pixels follow core's Projection convention: u right, v down, (0,0) the centre of the first
// pixel; the default principal point is the image centre ((W-1)/2, (H-1)/2). Detector pixel
// spacing is (u, v) = (column spacing, row spacing); note that DICOM's Imager Pixel Spacing
// (0018,1164) lists row spacing first.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/types/geometry.hpp"

namespace cathflow::registration {

struct CArmGeometry {
  double primary_angle_deg = 0;                          // LAO +, RAO -
  double secondary_angle_deg = 0;                        // cranial +, caudal -
  double source_to_image_mm = 1200;                      // SID, source to detector centre
  double source_to_isocentre_mm = 800;                   // SOD, source to isocentre
  std::array<double, 2> pixel_spacing_mm{0.2, 0.2};      // at the detector: (u, v)
  int width = 1024;                                      // columns
  int height = 1024;                                     // rows
  std::optional<std::array<double, 2>> principal_point;  // pixels; default the image centre

  std::array<double, 2> principal_point_or_centre() const {
    return principal_point.value_or(std::array<double, 2>{(width - 1) / 2.0, (height - 1) / 2.0});
  }
};

/// Problems with the geometry, one sentence each naming the field, what is expected and what was
/// found; empty when usable.
std::vector<std::string> geometry_problems(const CArmGeometry& g);

/// The C-arm's unit axes in the carm frame for the given angles.
struct CArmAxes {
  Vec3 u;  // image right
  Vec3 v;  // image down
  Vec3 d;  // isocentre -> detector (the central ray's direction)
};
CArmAxes carm_axes(double primary_angle_deg, double secondary_angle_deg);

/// X-ray source position in the carm frame.
Vec3 source_position(const CArmGeometry& g);
/// Where the central ray meets the detector (the principal point), in the carm frame.
Vec3 detector_centre(const CArmGeometry& g);
/// The 3-D position (carm frame) of detector pixel (u, v).
Vec3 detector_point(const CArmGeometry& g, double u, double v);

/// The 3x4 projection from frame `from` (default "carm") to pixels. Its third row is scaled so
/// that the homogeneous w is the depth along the central ray from the source, in mm.
/// Throws std::invalid_argument listing geometry_problems() when the geometry is unusable.
Projection carm_projection(const CArmGeometry& g, const std::string& from = "carm");

/// Size of one detector pixel back-projected to the isocentre plane, in mm (the mean of u and v
/// spacing times SOD / SID). Uses the Projection's own fields.
double pixel_size_at_isocentre_mm(const Projection& p);

/// Human-readable one-paragraph description (angles in clinical terms, distances, matrix).
std::string describe(const CArmGeometry& g);
std::string describe(const Projection& p);

/// "RAO 32.0 / CRA 2.0", "LAO 90.0", "AP 0.0" ...
std::string clinical_angles(double primary_angle_deg, double secondary_angle_deg);

}  // namespace cathflow::registration
