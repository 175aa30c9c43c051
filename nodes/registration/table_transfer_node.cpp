// registration.TableTransfer — MR table top -> X-ray table top, from a calibration file: the
// XMR suite's sliding table top docks on the X-ray table, so the transfer is a translation
// measured once (and re-checked) by the site's calibration.
#include <memory>
#include <sstream>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "nodes/registration/calibration.hpp"
#include "nodes/registration/frames.hpp"
#include "nodes/registration/rigid.hpp"

namespace cathflow::registration {
namespace {

class TableTransfer final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.TableTransfer",
               "Emits, once, the MR table -> X-ray table transform ('mr_table' -> 'xray_table') "
               "read from a calibration file (graphs/calibration/ format; the transform may be "
               "stored in either direction). The paper's sliding table top makes it a pure "
               "translation; a rotation in the file is applied too, and reported when larger than "
               "max_rotation_deg. Missing or invalid fields are errors naming the file, field, "
               "what was expected and what was found.")
        .source()
        .output("transform", "Transform",
                "MR table -> X-ray table, frames 'mr_table' -> 'xray_table'")
        .param(ParamDecl::path("calibration", "calibration/xmr_example.json",
                               "calibration file holding the 'mr_table' -> 'xray_table' transform"))
        .param(ParamDecl::real("max_rotation_deg", 0.5,
                               "warn when the calibrated transfer rotates by more than this (a "
                               "sliding table should only translate)")
                   .range(0, 180)
                   .with_unit("deg"));
  }

  void configure(const Params& p) override {
    const auto path = p.get_path("calibration");
    if (path.empty())
      throw std::invalid_argument("param calibration: expected a calibration file, found nothing");
    const CalibrationFile f = read_calibration_file(path);
    transform_ = f.require(kFrameMrTable, kFrameXrayTable);
    const double rot = rotation_angle_rad(transform_.matrix) * kRadToDeg;
    const Vec3 t = translation_of(transform_.matrix);
    std::ostringstream os;
    os << "table transfer from " << path.string() << " (dated " << f.date << "): translation ("
       << t.x << ", " << t.y << ", " << t.z << ") mm, rotation " << rot << " deg";
    info_ = os.str();
    if (rot > p.get_float("max_rotation_deg"))
      warning_ = path.string() + ": the MR -> X-ray table transfer rotates by " +
                 std::to_string(rot) + " deg (more than max_rotation_deg " +
                 std::to_string(p.get_float("max_rotation_deg")) +
                 "); a sliding table top should only translate — check the calibration";
  }

  bool generate(Context& ctx) override {
    ctx.info(info_);
    if (!warning_.empty()) ctx.warn(warning_);
    ctx.emit("transform", std::make_shared<const Transform>(transform_));
    return false;
  }

 private:
  Transform transform_;
  std::string info_, warning_;
};
CATHFLOW_REGISTER_NODE(TableTransfer);

}  // namespace
}  // namespace cathflow::registration
