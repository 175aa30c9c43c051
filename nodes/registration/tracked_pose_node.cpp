// registration.TrackedPose — turns optical-tracker poses of the X-ray table and the C-arm into
// the chain's time-stamped 'xray_table' -> 'carm' transform, so the overlay follows table and
// C-arm motion.
#include <cmath>
#include <memory>
#include <optional>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "core/types/geometry.hpp"
#include "nodes/registration/calibration.hpp"
#include "nodes/registration/chain.hpp"
#include "nodes/registration/frames.hpp"

namespace cathflow::registration {
namespace {

class TrackedPose final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.TrackedPose",
               "Combines the latest tracked poses of the X-ray table and the C-arm into the "
               "transform 'xray_table' -> 'carm' (where the table sits relative to the C-arm's "
               "isocentre), emitted with the time stamp of the pose that triggered it, whenever "
               "either pose updates. A pose's transform maps its marker frame to the tracker "
               "frame; both tools must share the tracker frame. The optional calibration file "
               "gives each marker's place on its device: transforms '<table marker>' -> "
               "'xray_table' and '<C-arm marker>' -> 'carm', found by the marker frame names the "
               "poses carry (transform.from); without it the markers are taken to be the device "
               "frames "
               "themselves. result = (C-arm marker -> carm) o (tracker -> C-arm marker) o (table "
               "marker -> tracker) o (xray_table -> table marker). Poses the tracker marks as not "
               "visible are skipped with a warning (the last transform holds downstream). Poses "
               "come from devices.TrackingStream (tracker, OpenIGTLink or a recorded file).")
        .input("pose", "Pose",
               "tracked poses of both tools, in time order, told apart by tool name")
        .output("transform", "Transform",
                "X-ray table -> C-arm isocentre frame, frames 'xray_table' -> 'carm'")
        .param(
            ParamDecl::string("table_tool", "xray_table", "tool name of the X-ray table's marker"))
        .param(ParamDecl::string("carm_tool", "carm", "tool name of the C-arm's marker"))
        .param(
            ParamDecl::path("calibration", "",
                            "optional calibration file with the marker -> 'xray_table' and "
                            "marker -> 'carm' transforms; empty = markers are the device frames"))
        .param(ParamDecl::real("max_skew_ms", 100,
                               "warn when the table and C-arm poses combined are further apart "
                               "in time than this")
                   .range(0, 1e6)
                   .with_unit("ms"));
  }

  void configure(const Params& p) override {
    table_tool_ = p.get_string("table_tool");
    carm_tool_ = p.get_string("carm_tool");
    if (table_tool_.empty() || carm_tool_.empty() || table_tool_ == carm_tool_)
      throw std::invalid_argument(
          "params table_tool and carm_tool: expected two different, "
          "non-empty tool names, found \"" +
          table_tool_ + "\" and \"" + carm_tool_ + "\"");
    max_skew_ns_ = static_cast<std::int64_t>(p.get_float("max_skew_ms") * 1e6);
    const auto cal = p.get_path("calibration");
    if (!cal.empty()) {
      calibration_ = read_calibration_file(cal);
      // Fail early when the file cannot hold the marker calibrations at all.
      for (const char* to : {kFrameXrayTable, kFrameCarm}) {
        bool any = false;
        for (const auto& t : calibration_->transforms) any = any || t.to == to || t.from == to;
        if (!any)
          throw CalibrationError(
              calibration_->file, "/transforms",
              std::string("a transform from the tracked marker to \"") + to + "\"",
              "only: " + calibration_->list_transforms());
      }
    }
  }

  void process(Context& ctx) override {
    const auto pose = ctx.in<Pose>("pose");
    const bool is_table = pose->tool == table_tool_;
    if (!is_table && pose->tool != carm_tool_) {
      if (unknown_tools_warned_++ == 0)
        ctx.warn("pose of unknown tool \"" + pose->tool + "\" ignored (expected \"" + table_tool_ +
                 "\" or \"" + carm_tool_ + "\")");
      return;
    }
    auto& slot = is_table ? table_ : carm_;
    auto& lost = is_table ? table_lost_ : carm_lost_;
    if (!pose->valid) {
      if (!lost)
        ctx.warn("the tracker does not see the " + std::string(is_table ? "table" : "C-arm") +
                 " marker (tool \"" + pose->tool + "\"); holding the last transform");
      lost = true;
      return;
    }
    if (lost) ctx.info("the tracker sees the tool \"" + pose->tool + "\" again");
    lost = false;
    slot = *pose;
    if (!table_ || !carm_) return;

    const Transform& pt = table_->transform;
    const Transform& pc = carm_->transform;
    if (pt.to != pc.to)
      throw std::invalid_argument(
          "node '" + ctx.node_id() + "': the table pose maps to tracker frame '" + pt.to +
          "' but the C-arm pose to '" + pc.to + "'; expected both in the same tracker frame");
    const Transform table_marker_to_table = marker_calibration(ctx, pt, kFrameXrayTable);
    const Transform carm_marker_to_carm = marker_calibration(ctx, pc, kFrameCarm);
    Transform pose_t = pt, pose_c = pc;
    if (pose_t.from.empty()) pose_t.from = table_marker_to_table.from;
    if (pose_c.from.empty()) pose_c.from = carm_marker_to_carm.from;
    const Transform t = compose_chain({
        {"the inverse table marker calibration", table_marker_to_table.inverse()},
        {"the table pose (tool \"" + table_tool_ + "\")", pose_t},
        {"the inverse C-arm pose (tool \"" + carm_tool_ + "\")", pose_c.inverse()},
        {"the C-arm marker calibration", carm_marker_to_carm},
    });
    const std::int64_t skew = std::llabs(table_->timestamp_ns - carm_->timestamp_ns);
    if (skew > max_skew_ns_) {
      if (!skew_warned_)
        ctx.warn("table and C-arm poses are " + num(skew / 1e6) +
                 " ms apart (more than max_skew_ms); the transform may lag a motion");
      skew_warned_ = true;
    } else {
      skew_warned_ = false;
    }
    ctx.emit("transform", std::make_shared<const Transform>(t));
  }

 private:
  // marker -> device frame: from the calibration file by the pose's marker frame name, or the
  // identity (marker = device frame) without a file.
  Transform marker_calibration(Context& ctx, const Transform& pose, const char* device) const {
    if (!calibration_) return Transform{Mat4::identity(), pose.from, device};
    if (pose.from.empty())
      throw std::invalid_argument("node '" + ctx.node_id() + "': the tracked pose of the " +
                                  device +
                                  " marker names no marker frame (transform.from is "
                                  "empty), so the calibration " +
                                  calibration_->file + " cannot be matched to it");
    try {
      return calibration_->require(pose.from, device);
    } catch (const CalibrationError& e) {
      throw std::invalid_argument("node '" + ctx.node_id() + "': tracked marker frame '" +
                                  pose.from + "': " + e.what());
    }
  }

  std::string table_tool_, carm_tool_;
  std::int64_t max_skew_ns_ = 100'000'000;
  std::optional<CalibrationFile> calibration_;
  std::optional<Pose> table_, carm_;
  bool table_lost_ = false, carm_lost_ = false, skew_warned_ = false;
  int unknown_tools_warned_ = 0;
};
CATHFLOW_REGISTER_NODE(TrackedPose);

}  // namespace
}  // namespace cathflow::registration
