// registration.FiducialCorrection — refines the registration from fiducial markers: their 3-D
// positions (from MRI, mm) and their 2-D positions picked on the X-ray image.
#include <cstdio>
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "nodes/registration/calibration.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/registration/fiducial.hpp"

namespace cathflow::registration {
namespace {

class FiducialCorrection final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.FiducialCorrection",
               "Refines the rigid pose behind a C-arm projection so that fiducial markers land on "
               "their observed pixels (OpenCV solvePnP, Levenberg-Marquardt starting from the "
               "incoming pose; intrinsics are the projection's own SID, pixel spacing and "
               "principal point). The fiducials file (graphs/calibration/ format, section "
               "'fiducials') gives each marker's 3-D position in the projection's source frame "
               "(mm) and its pixel (u, v); at least 4, not collinear. Reports the RMS "
               "reprojection error before and after, in pixels and in mm at the isocentre plane "
               "(pixels x spacing x SOD / SID), and warns when it stays above max_rms_px.")
        .input("projection", "Projection",
               "the registration to refine, from the fiducials' frame (e.g. 'patient') to pixels")
        .output("projection", "Projection", "the corrected projection (same frames)")
        .output("correction", "Transform",
                "the rigid correction applied before the incoming projection (frame -> same frame)")
        .output("rms_px", "Float", "RMS reprojection error after correction, pixels")
        .output("rms_mm", "Float", "RMS reprojection error after correction, mm at the isocentre")
        .param(ParamDecl::path("fiducials", "",
                               "file with the fiducials (3-D position in mm and pixel position)"))
        .param(ParamDecl::real("max_rms_px", 3.0,
                               "warn when the RMS reprojection error after correction exceeds "
                               "this")
                   .range(0, 1e4)
                   .with_unit("px"))
        .param(ParamDecl::real("max_correction_mm", 10.0,
                               "warn when the correction moves the fiducials' centroid by more "
                               "than this (a large correction means the chain or the picks are "
                               "wrong)")
                   .range(0, 1e4)
                   .with_unit("mm"))
        .param(ParamDecl::real("max_correction_deg", 5.0,
                               "warn when the correction rotates by more than this")
                   .range(0, 180)
                   .with_unit("deg"));
  }

  void configure(const Params& p) override {
    const auto path = p.get_path("fiducials");
    if (path.empty())
      throw std::invalid_argument("param fiducials: expected a fiducials file, found nothing");
    const CalibrationFile f = read_calibration_file(path);
    if (!f.fiducials)
      throw CalibrationError(f.file, "/fiducials", "a \"fiducials\" section with the markers",
                             "nothing (the field is missing)");
    file_ = f.file;
    frame_ = f.fiducials->frame;
    for (const auto& fd : f.fiducials->points) {
      points_.push_back(fd.position_mm);
      pixels_.push_back(fd.pixel);
    }
    if (points_.size() < 4)
      throw CalibrationError(f.file, "/fiducials/points", "at least 4 fiducials",
                             std::to_string(points_.size()));
    max_rms_px_ = p.get_float("max_rms_px");
    max_correction_mm_ = p.get_float("max_correction_mm");
    max_correction_deg_ = p.get_float("max_correction_deg");
  }

  void process(Context& ctx) override {
    const auto proj = ctx.in<Projection>("projection");
    if (proj->from != frame_)
      throw std::invalid_argument(
          "node '" + ctx.node_id() + "': frame mismatch: the fiducials in " + file_ +
          " are in frame '" + frame_ + "' but the input projection maps frame '" + proj->from +
          "'; expected a projection from '" + frame_ + "'");
    FiducialFit fit;
    try {
      fit = refine_with_fiducials(*proj, points_, pixels_);
    } catch (const std::exception& e) {
      throw std::runtime_error("node '" + ctx.node_id() + "' (" + file_ + "): " + e.what());
    }
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "%zu fiducials: RMS %.3f px before, %.3f px (%.3f mm at the isocentre) after, "
                  "max %.3f px; correction %.3f deg, %.3f mm at the fiducials' centroid",
                  points_.size(), fit.rms_before_px, fit.rms_after_px, fit.rms_after_mm,
                  fit.max_after_px, fit.rotation_deg, fit.translation_mm);
    ctx.info(buf);
    if (fit.rms_after_px > max_rms_px_)
      ctx.warn("fiducial RMS reprojection error " + std::to_string(fit.rms_after_px) +
               " px exceeds max_rms_px " + std::to_string(max_rms_px_) +
               ": check the fiducial picks in " + file_);
    if (fit.translation_mm > max_correction_mm_ || fit.rotation_deg > max_correction_deg_) {
      std::snprintf(buf, sizeof buf,
                    "the fiducial correction is large (%.2f mm, %.2f deg; limits %.2f mm, %.2f "
                    "deg): check the registration chain and the fiducial picks in ",
                    fit.translation_mm, fit.rotation_deg, max_correction_mm_, max_correction_deg_);
      ctx.warn(buf + file_);
    }
    ctx.emit("projection", std::make_shared<const Projection>(fit.corrected));
    ctx.emit("correction", std::make_shared<const Transform>(fit.correction));
    ctx.emit("rms_px", std::make_shared<const double>(fit.rms_after_px));
    ctx.emit("rms_mm", std::make_shared<const double>(fit.rms_after_mm));
  }

 private:
  std::string file_, frame_;
  std::vector<Vec3> points_;
  std::vector<std::array<double, 2>> pixels_;
  double max_rms_px_ = 3;
  double max_correction_mm_ = 10, max_correction_deg_ = 5;
};
CATHFLOW_REGISTER_NODE(FiducialCorrection);

}  // namespace
}  // namespace cathflow::registration
