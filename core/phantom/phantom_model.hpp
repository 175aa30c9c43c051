// cathflow/core/phantom/phantom_model.hpp — the analytic beating-heart model (shared contract).
//
// One definition of the synthetic heart, used by nodes/io (rasterising it to DICOM), nodes/meshing
// (exact surface distances), nodes/segmentation (Dice against truth) and the tests. See
// /work/notes/phantom_api.md.
//
// Anatomy, in a "heart frame" (mm) whose origin is the LV endocardial apex and whose +z axis is the
// LV long axis from apex to base:
//   - LV blood pool: an ellipsoid centred at (0, 0, c) with semi-axes (a, b, c), cut by the base
//     plane z = L (c < L < 2c): a truncated prolate ellipsoid;
//   - LV myocardium: the confocal-free "outer" ellipsoid with the same centre and semi-axes
//     (a + t, b + t, c + t), cut by the same plane, minus the blood pool. t is solved per phase so
//     that the myocardial volume stays constant (incompressible muscle);
//   - RV blood pool: an ellipsoid beside the LV (centre offset along +x) cut by the base plane,
//   minus
//     the LV outer ellipsoid: a crescent wrapped against the septum; a thin RV free wall around it.
// The heart frame maps to patient coordinates (DICOM LPS, mm) by a fixed rotation + translation.
// Short-axis image slices are perpendicular to the long axis; with `oblique` the long axis is
// tilted the way a real heart's is and the image planes are oblique, otherwise it is the patient
// z axis and the slices are axial.
//
// Volumes: the LV blood pool is analytic (exact); the RV is integrated with closed-form
// cross-section areas and composite Gauss–Legendre quadrature along the long axis (< 1e-6
// relative). lv_blood_surface_distance is the exact unsigned distance to the closed surface of the
// blood pool (ellipsoid patch below the base plane plus the flat base cap), by Eberly's robust
// bisection.
#pragma once

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/types/volume.hpp"

namespace cathflow::phantom {

struct PhantomOptions {
  int phases = 20;
  int slices = 12;
  int matrix = 256;
  Vec3 spacing{1.5, 1.5, 8.0};        // mm (column, row, slice)
  bool oblique = false;               // oblique short-axis orientation
  std::string contrast = "enhanced";  // or "unenhanced"
  double snr = 20;                    // blood signal / noise sigma (Rician)
  std::uint64_t seed = 1;
  double heart_rate_bpm = 70;

  /// Throws std::invalid_argument naming the field, the expected range and the value found.
  void validate() const;
  nlohmann::ordered_json to_json() const;
  static PhantomOptions from_json(const nlohmann::ordered_json& j);
};

/// An axis-aligned ellipsoid in the heart frame.
struct Ellipsoid {
  Vec3 centre;
  Vec3 semi_axes;  // along heart x, y, z
  /// (x/a)^2 + (y/b)^2 + (z/c)^2 of the point relative to the centre; <= 1 inside.
  double level(const Vec3& q) const;
};

/// The shape of one phase, in the heart frame.
struct PhaseShape {
  int index = 0;
  double cycle_fraction = 0;  // 0..1, position in the RR interval
  double trigger_time_ms = 0;
  Ellipsoid lv_blood;  // endocardium
  Ellipsoid lv_outer;  // epicardium
  double base_z = 0;   // base plane z = base_z (everything above is cut)
  Ellipsoid rv_blood;  // minus lv_outer, cut by the base plane
  Ellipsoid rv_outer;  // RV free wall outer surface
  double lv_volume_ml = 0;
  double rv_volume_ml = 0;
  double lv_myocardium_ml = 0;
};

/// Tissue classes of the phantom (what a voxel centre is made of).
enum class Tissue : std::uint8_t {
  Air = 0,
  Body = 1,
  LvBlood = 2,
  LvWall = 3,
  RvBlood = 4,
  RvWall = 5
};

class HeartModel {  // the anatomy at each phase, in patient LPS mm
 public:
  explicit HeartModel(PhantomOptions o);
  static HeartModel from_truth(const nlohmann::ordered_json& truth);  // round trip of truth()
  nlohmann::ordered_json truth() const;                               // the content of truth.json
  const PhantomOptions& options() const { return opt_; }
  int phase_count() const { return static_cast<int>(phases_.size()); }
  double trigger_time_ms(int phase) const;
  double nominal_interval_ms() const { return 60000.0 / opt_.heart_rate_bpm; }
  VolumeGeometry geometry() const { return geom_; }  // size, spacing, index_to_patient
  bool in_lv_blood(int phase, const Vec3& p) const;
  bool in_lv_wall(int phase, const Vec3& p) const;  // myocardium
  bool in_rv_blood(int phase, const Vec3& p) const;
  double lv_blood_surface_distance(int phase, const Vec3& p) const;  // unsigned, mm, exact
  double lv_volume_ml(int phase) const;                              // exact (analytic)
  double rv_volume_ml(int phase) const;  // closed-form areas + Gauss–Legendre along the axis

  // Additions beyond the contract.
  bool in_rv_wall(int phase, const Vec3& p) const;
  bool in_body(const Vec3& p) const;  // the chest (outside is air)
  Tissue tissue(int phase, const Vec3& p) const;
  /// Signed distance to the LV blood-pool surface: negative inside.
  double lv_blood_signed_distance(int phase, const Vec3& p) const;
  /// Closest point of the LV blood-pool surface to p (patient mm).
  Vec3 lv_blood_closest_point(int phase, const Vec3& p) const;
  double lv_myocardium_volume_ml(int phase) const;
  const PhaseShape& shape(int phase) const;
  /// Heart frame -> patient (LPS mm): p = origin + axes * q.
  Mat4 heart_to_patient() const { return heart_to_patient_; }
  Vec3 to_heart(const Vec3& p) const;
  Vec3 to_patient(const Vec3& q) const;
  /// The analytic LV volume curve of the model (ml) at a cycle fraction in [0, 1).
  static double lv_volume_curve_ml(double cycle_fraction);

 private:
  HeartModel() = default;
  void build_geometry();
  const PhaseShape& at(int phase) const;

  PhantomOptions opt_;
  std::vector<PhaseShape> phases_;
  Mat4 heart_to_patient_ = Mat4::identity();
  Mat4 patient_to_heart_ = Mat4::identity();
  VolumeGeometry geom_;
};

/// Volume (mm^3) of an ellipsoid cut by the plane z = zcut (the part with z <= zcut).
double truncated_ellipsoid_volume_mm3(const Ellipsoid& e, double zcut);

/// Robust closest point on an ellipsoid surface (semi-axes e, centred at 0, axis-aligned) to y.
/// Returns the distance; `closest` receives the point. Eberly's bisection; exact to rounding.
double closest_point_on_ellipsoid(const Vec3& semi_axes, const Vec3& y, Vec3& closest);
/// Same for an ellipse (semi-axes e0, e1) in the plane.
double closest_point_on_ellipse(double e0, double e1, double y0, double y1, double& x0, double& x1);

}  // namespace cathflow::phantom
