// Fiducial correction with OpenCV solvePnP (see fiducial.hpp). OpenCV stays inside this file.
#include "nodes/registration/fiducial.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "nodes/registration/carm.hpp"
#include "nodes/registration/rigid.hpp"

namespace cathflow::registration {

namespace {

struct Pinhole {
  double fu, fv, cu, cv;
  Mat4 pose;  // rows (u-hat, v-hat, d) and translation: the left-handed detector-view pose
};

Pinhole decompose(const Projection& p) {
  if (p.source_to_image_mm <= 0 || p.pixel_spacing[0] <= 0 || p.pixel_spacing[1] <= 0)
    throw std::invalid_argument(
        "fiducial correction needs the projection's C-arm intrinsics: expected source_to_image_mm "
        "> 0 and pixel spacing > 0, found SID " +
        std::to_string(p.source_to_image_mm) + " mm, spacing " +
        std::to_string(p.pixel_spacing[0]) + " x " + std::to_string(p.pixel_spacing[1]) + " mm");
  Pinhole h{p.source_to_image_mm / p.pixel_spacing[0], p.source_to_image_mm / p.pixel_spacing[1],
            p.principal_point[0], p.principal_point[1], Mat4::identity()};
  const double s = std::sqrt(p.P[8] * p.P[8] + p.P[9] * p.P[9] + p.P[10] * p.P[10]);
  if (!(s > 0))
    throw std::invalid_argument("fiducial correction: the projection's third row is zero");
  for (int c = 0; c < 4; ++c) {
    const double r2 = p.P[8 + c] / s;
    h.pose(0, c) = (p.P[c] / s - h.cu * r2) / h.fu;
    h.pose(1, c) = (p.P[4 + c] / s - h.cv * r2) / h.fv;
    h.pose(2, c) = r2;
  }
  // The 3x3 part must be orthonormal (left-handed: determinant -1).
  Mat4 mirrored = h.pose;
  for (int c = 0; c < 4; ++c) mirrored(0, c) = -mirrored(0, c);
  const double e = rigidity_error(mirrored);
  if (e > 1e-6)
    throw std::invalid_argument(
        "fiducial correction: the projection is not a C-arm pinhole projection of a rigid motion "
        "of frame '" +
        p.from + "' with its own intrinsics (pose residual " + std::to_string(e) +
        "); connect the projection from the fiducials' frame (mm), not from voxel indices");
  return h;
}

}  // namespace

double rms_reprojection_px(const Projection& p, const std::vector<Vec3>& points,
                           const std::vector<std::array<double, 2>>& pixels) {
  if (points.empty() || points.size() != pixels.size()) return 0;
  double s = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto q = p.project(points[i]);
    s += (q[0] - pixels[i][0]) * (q[0] - pixels[i][0]) +
         (q[1] - pixels[i][1]) * (q[1] - pixels[i][1]);
  }
  return std::sqrt(s / static_cast<double>(points.size()));
}

FiducialFit refine_with_fiducials(const Projection& p, const std::vector<Vec3>& points,
                                  const std::vector<std::array<double, 2>>& pixels) {
  if (points.size() != pixels.size())
    throw std::invalid_argument("fiducial correction: " + std::to_string(points.size()) +
                                " 3-D positions but " + std::to_string(pixels.size()) +
                                " pixel positions; expected one of each per fiducial");
  if (points.size() < 4)
    throw std::invalid_argument("fiducial correction: expected at least 4 fiducials, found " +
                                std::to_string(points.size()));
  // Non-collinear: the largest distance from the line through the two farthest-apart points.
  Vec3 centroid{};
  for (const auto& q : points) centroid += q;
  centroid = centroid / static_cast<double>(points.size());
  std::size_t ia = 0, ib = 0;
  double best = -1;
  for (std::size_t i = 0; i < points.size(); ++i)
    for (std::size_t j = i + 1; j < points.size(); ++j)
      if (const double d = norm(points[i] - points[j]); d > best) best = d, ia = i, ib = j;
  const Vec3 axis = normalized(points[ib] - points[ia]);
  double off = 0;
  for (const auto& q : points) off = std::max(off, norm(cross(q - points[ia], axis)));
  if (best < 1e-6 || off < 1e-3 * std::max(best, 1.0))
    throw std::invalid_argument(
        "fiducial correction: the fiducials are (nearly) collinear; expected them spread in at "
        "least two directions");

  const Pinhole h = decompose(p);
  for (std::size_t i = 0; i < points.size(); ++i) {
    double w = 0;
    p.project(points[i], &w);
    if (!(w > 0))
      throw std::invalid_argument("fiducial correction: fiducial " + std::to_string(i + 1) +
                                  " lies behind the X-ray source in the current projection");
  }

  // OpenCV camera: rows (-u-hat, v-hat, d) (a proper rotation), image u mirrored about cu.
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (std::size_t i = 0; i < points.size(); ++i) {
    obj.emplace_back(points[i].x, points[i].y, points[i].z);
    img.emplace_back(2 * h.cu - pixels[i][0], pixels[i][1]);
  }
  cv::Matx33d R;
  cv::Vec3d t;
  for (int r = 0; r < 3; ++r) {
    const double sign = r == 0 ? -1.0 : 1.0;
    for (int c = 0; c < 3; ++c) R(r, c) = sign * h.pose(r, c);
    t[r] = sign * h.pose(r, 3);
  }
  cv::Mat rvec;
  cv::Rodrigues(R, rvec);
  cv::Mat tvec = cv::Mat(t).clone();
  const cv::Matx33d K(h.fu, 0, h.cu, 0, h.fv, h.cv, 0, 0, 1);
  bool ok = false;
  try {
    ok = cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(std::string("fiducial correction: OpenCV solvePnP failed: ") +
                             e.what());
  }
  if (!ok) throw std::runtime_error("fiducial correction: OpenCV solvePnP did not converge");
  cv::Matx33d R2;
  cv::Rodrigues(rvec, R2);
  Mat4 pose2 = Mat4::identity();
  for (int r = 0; r < 3; ++r) {
    const double sign = r == 0 ? -1.0 : 1.0;
    for (int c = 0; c < 3; ++c) pose2(r, c) = sign * R2(r, c);
    pose2(r, 3) = sign * tvec.at<double>(r);
  }
  for (int i = 0; i < 16; ++i)
    if (!std::isfinite(pose2.m[i]))
      throw std::runtime_error("fiducial correction: solvePnP returned a non-finite pose");

  FiducialFit fit;
  fit.correction = Transform{inverse(h.pose) * pose2, p.from, p.from};
  fit.corrected = compose(fit.correction, p);
  fit.rms_before_px = rms_reprojection_px(p, points, pixels);
  fit.rms_after_px = rms_reprojection_px(fit.corrected, points, pixels);
  fit.rms_after_mm = fit.rms_after_px * pixel_size_at_isocentre_mm(p);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto q = fit.corrected.project(points[i]);
    const double r = std::hypot(q[0] - pixels[i][0], q[1] - pixels[i][1]);
    fit.residuals_px.push_back(r);
    fit.max_after_px = std::max(fit.max_after_px, r);
  }
  fit.rotation_deg = rotation_angle_rad(fit.correction.matrix) * kRadToDeg;
  fit.translation_mm = norm(fit.correction.apply(centroid) - centroid);
  return fit;
}

}  // namespace cathflow::registration
