// The simulated XMR procedure and the tracking-noise model (see simulation.hpp).
#include "nodes/registration/simulation.hpp"

#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "nodes/registration/rigid.hpp"

namespace cathflow::registration {

namespace {

VolumeGeometry oblique_mri(const Vec3& centre) {
  VolumeGeometry g;
  g.size = {256, 256, 12};
  g.spacing = {1.5, 1.5, 8.0};
  // A short-axis-like orientation: rows and columns tilted off the patient axes.
  const Mat4 R = rotation_axis_angle({0.4, -0.7, 0.3}, 0.9);
  const Vec3 row = R.transform_vector({1, 0, 0}), col = R.transform_vector({0, 1, 0});
  const Vec3 normal = cross(row, col);
  const Vec3 half = row * (g.spacing[0] * (g.size[0] - 1) / 2.0) +
                    col * (g.spacing[1] * (g.size[1] - 1) / 2.0) +
                    normal * (g.spacing[2] * (g.size[2] - 1) / 2.0);
  g.index_to_patient =
      Mat4::from_axes(row * g.spacing[0], col * g.spacing[1], normal * g.spacing[2], centre - half);
  return g;
}

}  // namespace

SimulatedSuite default_simulated_suite(double primary_deg, double secondary_deg) {
  const Vec3 heart{15, 25, -30};
  return make_simulated_suite(oblique_mri(heart), heart, primary_deg, secondary_deg);
}

SimulatedSuite make_simulated_suite(const VolumeGeometry& mri, const Vec3& heart_centre_patient,
                                    double primary_deg, double secondary_deg) {
  SimulatedSuite s;
  s.heart_centre_patient = heart_centre_patient;
  s.mri = mri;
  s.position = PatientPosition::HFS;
  s.scanner_to_mr_table = {Mat4::translation({0, -118, 1150}), "mr_scanner", kFrameMrTable};
  s.mr_to_xray_table = {Mat4::translation({1.8, -0.6, -3150.4}), kFrameMrTable, kFrameXrayTable};
  s.table_marker_to_table = {Mat4::translation({-350, 20, -900}) * rotation_xyz_deg({0, 0, 90}),
                             "table_marker", kFrameXrayTable};
  s.carm_marker_to_carm = {Mat4::translation({0, -950, -200}) * rotation_xyz_deg({90, 0, 0}),
                           "carm_marker", kFrameCarm};
  s.carm.primary_angle_deg = primary_deg;
  s.carm.secondary_angle_deg = secondary_deg;
  s.carm.source_to_image_mm = 1200;
  s.carm.source_to_isocentre_mm = 800;
  s.carm.pixel_spacing_mm = {0.2, 0.2};
  s.carm.width = s.carm.height = 1024;

  // The tracker sees the C-arm marker from across the room.
  s.carm_pose = {Mat4::translation({250, -1400, 2300}) * rotation_xyz_deg({-20, 35, 160}),
                 "carm_marker", "tracker"};
  // The table is placed so that the heart sits 12 mm off the isocentre, turned 1.5 degrees.
  const Transform p2x = compose(suite_patient_to_mr_table(s), s.mr_to_xray_table);
  const Vec3 heart_xt = p2x.apply(s.heart_centre_patient);
  const Mat4 table_to_carm = Mat4::translation({6, -4, 9.5}) *
                             rotation_axis_angle({0, 0, 1}, 1.5 * kDegToRad) *
                             Mat4::translation(-heart_xt);
  // xray_table -> carm = C_c o P_c^-1 o P_t o C_t^-1, so P_t = P_c o C_c^-1 o T o C_t.
  s.table_pose = {s.carm_pose.matrix * inverse(s.carm_marker_to_carm.matrix) * table_to_carm *
                      s.table_marker_to_table.matrix,
                  "table_marker", "tracker"};
  s.table_tool_markers = {{-200, 0, -75}, {200, 0, -75}, {200, 0, 75},
                          {-200, 0, 75},  {0, 25, 0},    {60, 0, -40}};
  s.carm_tool_markers = {{-150, -150, 0}, {150, -150, 0}, {150, 150, 0},
                         {-150, 150, 0},  {0, 0, 40},     {50, -80, -20}};
  return s;
}

Transform suite_patient_to_mr_table(const SimulatedSuite& s) {
  const Transform rot{patient_to_table_rotation(s.position), kFramePatient, "mr_scanner"};
  return compose(rot, s.scanner_to_mr_table);
}

Transform suite_xray_table_to_carm(const SimulatedSuite& s, const Transform& table_pose,
                                   const Transform& carm_pose) {
  return compose_chain({{"table marker calibration (inverse)", s.table_marker_to_table.inverse()},
                        {"table pose", table_pose},
                        {"C-arm pose (inverse)", carm_pose.inverse()},
                        {"C-arm marker calibration", s.carm_marker_to_carm}});
}

std::vector<ChainLink> suite_chain(const SimulatedSuite& s, const Transform& table_pose,
                                   const Transform& carm_pose) {
  return {{"DicomToPatient", index_to_patient_transform(s.mri)},
          {"PatientToTable", suite_patient_to_mr_table(s)},
          {"TableTransfer", s.mr_to_xray_table},
          {"TrackedPose", suite_xray_table_to_carm(s, table_pose, carm_pose)}};
}

Projection suite_projection(const SimulatedSuite& s, const Transform& table_pose,
                            const Transform& carm_pose, const std::string& first_frame) {
  auto links = suite_chain(s, table_pose, carm_pose);
  if (first_frame == kFramePatient)
    links.erase(links.begin());
  else if (first_frame != kFrameMriImage)
    throw std::invalid_argument(
        "suite_projection: expected first frame 'mri_image' or 'patient', "
        "found '" +
        first_frame + "'");
  return compose_chain(links, carm_projection(s.carm));
}

Mat4 fit_rigid(const std::vector<Vec3>& model, const std::vector<Vec3>& measured) {
  if (model.size() != measured.size() || model.size() < 3)
    throw std::invalid_argument("fit_rigid: expected at least 3 matching point pairs, found " +
                                std::to_string(model.size()) + " and " +
                                std::to_string(measured.size()));
  Vec3 cm{}, cs{};
  for (std::size_t i = 0; i < model.size(); ++i) {
    cm += model[i];
    cs += measured[i];
  }
  cm = cm / static_cast<double>(model.size());
  cs = cs / static_cast<double>(model.size());
  cv::Matx33d H = cv::Matx33d::zeros();
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Vec3 a = model[i] - cm, b = measured[i] - cs;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) H(r, c) += a[r] * b[c];
  }
  cv::Mat w, u, vt;
  cv::SVD::compute(cv::Mat(H), w, u, vt);
  if (w.at<double>(1) < 1e-9 * std::max(1.0, w.at<double>(0)))
    throw std::invalid_argument("fit_rigid: the points are collinear or coincident");
  const cv::Matx33d U(u), Vt(vt);
  cv::Matx33d D = cv::Matx33d::eye();
  D(2, 2) = cv::determinant(Vt.t() * U.t()) < 0 ? -1.0 : 1.0;
  const cv::Matx33d R = Vt.t() * D * U.t();
  Mat4 out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = R(r, c);
  const Vec3 t = cs - out.transform_vector(cm);
  out(0, 3) = t.x;
  out(1, 3) = t.y;
  out(2, 3) = t.z;
  return out;
}

Transform simulate_tracked_pose(const Transform& true_pose, const std::vector<Vec3>& markers,
                                double sigma_mm, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, sigma_mm);
  std::vector<Vec3> measured;
  measured.reserve(markers.size());
  for (const auto& m : markers)
    measured.push_back(true_pose.apply(m) + Vec3{n(rng), n(rng), n(rng)});
  return Transform{fit_rigid(markers, measured), true_pose.from, true_pose.to};
}

std::vector<Vec3> analytic_heart_points(const Vec3& centre, int n) {
  // Long axis from base to apex pointing left, anterior and down, as a heart's does.
  const Vec3 axis = normalized(Vec3{0.55, -0.45, -0.70});
  const Vec3 ref{0, 0, 1};
  const Vec3 rot_axis = cross(ref, axis);
  const Mat4 R = rotation_axis_angle(rot_axis, std::acos(dot(ref, axis)));
  std::vector<Vec3> pts;
  pts.reserve(static_cast<std::size_t>(n));
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    const double phi = golden * i;
    const Vec3 e{30 * r * std::cos(phi), 30 * r * std::sin(phi), 45 * z};
    pts.push_back(centre + R.transform_vector(e));
  }
  return pts;
}

}  // namespace cathflow::registration
