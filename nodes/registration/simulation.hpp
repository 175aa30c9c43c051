// nodes/registration/simulation.hpp — a simulated XMR procedure with known answers: an MRI
// volume geometry, the patient's position, the table transfer, tracker poses of the X-ray table
// and the C-arm (with their marker tools), and the C-arm geometry, chosen so that the heart sits
// near the C-arm's isocentre. Used by the registration tests, bench/registration_tre and any
// test that needs a consistent chain (the renderer's geometry test, simulated C-arm poses).
//
// Also the tracking-noise model: an optical tracker measures each marker of a tool with
// isotropic Gaussian noise and the tool's pose is the least-squares rigid fit (Kabsch / Arun's
// SVD method) of the tool's marker layout to the measured markers.
#pragma once

#include <random>
#include <vector>

#include "core/types/geometry.hpp"
#include "core/types/volume.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/registration/chain.hpp"
#include "nodes/registration/frames.hpp"

namespace cathflow::registration {

struct SimulatedSuite {
  VolumeGeometry mri;  // the MRI volume's geometry (oblique)
  PatientPosition position = PatientPosition::HFS;
  Transform scanner_to_mr_table;         // "mr_scanner" -> "mr_table"
  Transform mr_to_xray_table;            // "mr_table" -> "xray_table"
  Transform table_marker_to_table;       // "table_marker" -> "xray_table" (calibration)
  Transform carm_marker_to_carm;         // "carm_marker" -> "carm" (calibration)
  Transform table_pose;                  // "table_marker" -> "tracker" (true pose)
  Transform carm_pose;                   // "carm_marker" -> "tracker" (true pose)
  std::vector<Vec3> table_tool_markers;  // marker layout in "table_marker" (mm)
  std::vector<Vec3> carm_tool_markers;   // marker layout in "carm_marker" (mm)
  CArmGeometry carm;
  Vec3 heart_centre_patient;  // where the heart is, patient LPS mm
};

/// The default suite: HFS patient, oblique short-axis MRI, C-arm at `primary_deg` /
/// `secondary_deg`, heart within ~15 mm of the isocentre. Marker tools: the table plate spans
/// about 400 x 150 mm, the C-arm tool about 300 x 300 mm, each roughly a metre from the
/// isocentre (lever arms of that size are what make tracking noise matter).
SimulatedSuite default_simulated_suite(double primary_deg = 30, double secondary_deg = 15);
/// The same suite around a given MRI geometry and heart position (e.g. the phantom's).
SimulatedSuite make_simulated_suite(const VolumeGeometry& mri, const Vec3& heart_centre_patient,
                                    double primary_deg, double secondary_deg);

/// patient -> mr_table (patient position, then the scanner -> table calibration).
Transform suite_patient_to_mr_table(const SimulatedSuite& s);
/// xray_table -> carm from two tracker poses (what registration.TrackedPose computes).
Transform suite_xray_table_to_carm(const SimulatedSuite& s, const Transform& table_pose,
                                   const Transform& carm_pose);
/// The chain mri_image -> patient -> mr_table -> xray_table -> carm as links, with the given poses
/// (pass s.table_pose, s.carm_pose for the truth).
std::vector<ChainLink> suite_chain(const SimulatedSuite& s, const Transform& table_pose,
                                   const Transform& carm_pose);
/// The full projection from `first_frame` ("mri_image" or "patient") to pixels.
Projection suite_projection(const SimulatedSuite& s, const Transform& table_pose,
                            const Transform& carm_pose, const std::string& first_frame = "patient");

/// Least-squares rigid transform mapping `model[i]` onto `measured[i]` (at least 3 points, not
/// collinear); frames are left empty. Throws std::invalid_argument on degenerate input.
Mat4 fit_rigid(const std::vector<Vec3>& model, const std::vector<Vec3>& measured);

/// A tracker measurement of a tool whose true pose is `true_pose` (marker frame -> tracker):
/// each marker gets Gaussian noise of `sigma_mm` per axis, and the returned pose is the rigid
/// fit (frames copied from `true_pose`).
Transform simulate_tracked_pose(const Transform& true_pose, const std::vector<Vec3>& markers,
                                double sigma_mm, std::mt19937_64& rng);

/// Points on a heart-sized surface (an LV-like prolate ellipsoid, semi-axes 30, 30, 45 mm, long
/// axis tilted as a heart's is) around `centre` (patient mm): `n` points, deterministic.
std::vector<Vec3> analytic_heart_points(const Vec3& centre, int n);

}  // namespace cathflow::registration
