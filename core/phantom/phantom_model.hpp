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

  // Realism (issue 31). `realism` only chooses the defaults below (PhantomOptions::preset);
  // every field can then be set on its own. With every field at its "simple" value the phantom is
  // rendered exactly as before (bit-identical), whatever `realism` says.
  std::string realism = "simple";  // "simple" or "patient"
  bool outflow_tract = false;      // LVOT + aortic root, continuous with the LV at the base
  bool left_atrium = false;        // LA beyond a thin, moving mitral valve plane
  bool rv_wrap = false;            // RV wrapping the septum; septum thinning to ~2.5 mm at base
  bool papillary = false;          // papillary muscles + trabeculae (dark; cavity in the truth)
  bool extra_structure = false;    // a bright stomach near the apex
  bool thorax = false;             // dark lungs beside the heart, a subcutaneous fat layer
  double coil_shading = 0;         // receive-coil field amplitude: 1 + coil_shading * g, |g| <= 1
  double flow_voids = 0;           // 0..1: signal lost at the core of the systolic LVOT jet
  double slice_shift_mm = 0;       // per-slice in-plane shift: each component uniform in +-this
  double hrv = 0;                  // relative SD of the RR interval between slices' breath-holds
  bool partial_volume = true;      // integrate across the slab (false: the slab's mid plane only)

  /// Options with every realism field at the preset's value ("simple" or "patient"; throws
  /// std::invalid_argument otherwise). Other fields keep their defaults.
  static PhantomOptions preset(const std::string& realism);
  /// Sets the realism fields of *this to the preset's values (other fields unchanged).
  void apply_preset(const std::string& realism);
  /// True when every realism field has its simple value: rendered as the original phantom.
  bool is_simple() const;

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
  Ellipsoid lv_blood;       // endocardium
  Ellipsoid lv_outer;       // epicardium
  double base_z = 0;        // base plane z = base_z (everything above is cut)
  Ellipsoid rv_blood;       // minus lv_outer, cut by the base plane
  Ellipsoid rv_outer;       // RV free wall outer surface
  double lv_volume_ml = 0;  // the LV cavity: blood pool (+ LVOT up to the aortic valve)
  double rv_volume_ml = 0;
  double lv_myocardium_ml = 0;

  // Realism (zero / empty when the option is off).
  double contraction = 0;     // 0 at end diastole .. 1 at end systole
  double lv_wall_mm = 0;      // equatorial myocardial thickness (the t of lv_outer)
  double lvot_volume_ml = 0;  // part of lv_volume_ml above the mitral plane (outflow tract)
  Vec3 ao_base;               // aortic axis point on the base plane (heart frame)
  Vec3 ao_dir{0, 0, 1};       // aortic axis direction (unit, heart frame)
  double ao_radius = 0;       // lumen radius (0: no outflow tract)
  double ao_valve_s = 0;      // distance along the axis from ao_base to the aortic valve plane
  double ao_top_s = 0;        // the root ends here (along the axis)
  bool aortic_valve_open = false;
  Ellipsoid la_blood, la_outer;  // LA blood / wall, above base_z + the valve thickness
  bool has_la = false;
  double septum_base_mm = 0;  // septal thickness at the base plane (rv_wrap), 0: = lv_wall_mm
  double flow_void = 0;       // flow-void depth at this state (flow_voids x systolic envelope)
  struct Capsule {
    Vec3 a, b;
    double r = 0;
  };
  std::vector<Capsule> papillary;  // papillary muscles (inside the cavity)
  double trabecula_depth_mm = 0;   // trabeculated layer depth inside the endocardium (0: none)
};

/// Tissue classes of the phantom (what a voxel centre is made of).
enum class Tissue : std::uint8_t {
  Air = 0,
  Body = 1,
  LvBlood = 2,
  LvWall = 3,
  RvBlood = 4,
  RvWall = 5,
  // realism (never produced by the simple phantom)
  LaBlood = 6,
  AortaBlood = 7,
  Papillary = 8,    // papillary muscles and trabeculae: inside the LV cavity (truth = cavity)
  Valve = 9,        // mitral valve plane, closed aortic valve
  VesselWall = 10,  // aortic and LA walls
  Extra = 11,       // the extra bright structure near the apex (stomach)
  Lung = 12,
  Fat = 13  // subcutaneous fat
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

  // ---- Realism truth (issue 31). Points are patient LPS mm of the anatomy *unshifted* (the
  // "corrected frame"); image_* functions take a point of slice k's image (shift applied). In the
  // simple phantom these reduce to the functions above (no shift, one state per phase).
  /// The LV cavity: bounded by the endocardium, the mitral valve plane (base_z) and the aortic
  /// valve plane; papillary muscles and trabeculae included (expert convention).
  bool in_lv_cavity(int phase, const Vec3& p) const;
  bool in_papillary(int phase, const Vec3& p) const;  // papillary muscle or trabecula
  bool in_la(int phase, const Vec3& p) const;         // left-atrial blood
  bool in_aorta(int phase, const Vec3& p) const;      // aortic blood above the aortic valve
  bool in_extra(const Vec3& p) const;                 // the extra structure (stomach)
  /// Tissue of a state (a PhaseShape) at a heart-frame point q; p is the same point in patient
  /// coordinates of the scanner (for the chest outline, which does not move with the heart).
  Tissue tissue_at(const PhaseShape& s, const Vec3& q, const Vec3& p_scanner) const;
  /// Slice k of phase p's image shows the heart in state slice_shape(p, k) (the state at that
  /// slice's trigger time, which heart-rate variability makes differ between slices), displaced
  /// in-plane by slice_shift_mm(k).
  const PhaseShape& slice_shape(int phase, int slice) const;
  /// [along +i (the image row direction, DICOM IOP's first vector), along +j] in mm: the
  /// anatomy of slice k appears displaced by this in its image.
  std::array<double, 2> slice_shift_mm(int slice) const;
  Vec3 slice_shift_vector(int slice) const;  // the same shift in patient mm
  double slice_rr_ms(int slice) const;       // RR interval of slice k's breath-hold
  double slice_trigger_time_ms(int phase, int slice) const;
  Tissue image_tissue(int phase, int slice, const Vec3& p) const;
  bool in_lv_cavity_image(int phase, int slice, const Vec3& p) const;
  /// What the images hold of the cavity: the sum over the slabs of the cavity volume inside each
  /// slab at that slice's own state (equals lv_volume_ml without heart-rate variability, when
  /// the slabs cover the cavity). With partial_volume off, each slab's mid-plane area x thickness.
  double lv_volume_in_slabs_ml(int phase) const;
  /// Cross-section area (mm^2) of the LV cavity of a state at heart-frame height z.
  static double cavity_area_mm2(const PhaseShape& s, double z);
  /// Heart-frame z of slice k's plane.
  double slice_z(int slice) const;
  // Centres (patient mm, unshifted) of the structures a segmentation must not reach.
  Vec3 rv_centre(int phase) const;
  Vec3 la_centre(int phase) const;            // nominal LA centre (also without left_atrium)
  Vec3 aortic_valve_centre(int phase) const;  // centre of the aortic valve plane
  Vec3 aorta_centre(int phase) const;         // centre of the aortic root above the valve
  Vec3 extra_centre() const;
  /// The smooth receive-coil field at a scanner point (1 = none); patient realism only.
  double coil_field(const Vec3& p) const;

 private:
  HeartModel() = default;
  void build_geometry();
  void build_realism();
  PhaseShape make_shape(double cycle_fraction) const;
  void add_realism(PhaseShape& s) const;
  nlohmann::ordered_json realism_truth() const;
  const PhaseShape& at(int phase) const;

  PhantomOptions opt_;
  std::vector<PhaseShape> phases_;
  Mat4 heart_to_patient_ = Mat4::identity();
  Mat4 patient_to_heart_ = Mat4::identity();
  VolumeGeometry geom_;
  // realism
  std::vector<PhaseShape> slice_shapes_;  // phase-major (phase * slices + slice); empty: phases_
  std::vector<std::array<double, 2>> slice_shift_;
  std::vector<double> slice_rr_;
  Vec3 coil_dir_{1, 0, 0}, coil_centre_;
};

/// Volume (mm^3) of an ellipsoid cut by the plane z = zcut (the part with z <= zcut).
double truncated_ellipsoid_volume_mm3(const Ellipsoid& e, double zcut);

/// Robust closest point on an ellipsoid surface (semi-axes e, centred at 0, axis-aligned) to y.
/// Returns the distance; `closest` receives the point. Eberly's bisection; exact to rounding.
double closest_point_on_ellipsoid(const Vec3& semi_axes, const Vec3& y, Vec3& closest);
/// Same for an ellipse (semi-axes e0, e1) in the plane.
double closest_point_on_ellipse(double e0, double e1, double y0, double y1, double& x0, double& x1);

}  // namespace cathflow::phantom
