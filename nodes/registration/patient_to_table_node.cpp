// registration.PatientToTable — DICOM patient coordinates -> MR table top, from the patient
// position (header or param) and the table offset (param or calibration file).
#include <memory>
#include <sstream>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/volume.hpp"
#include "nodes/registration/calibration.hpp"
#include "nodes/registration/frames.hpp"

namespace cathflow::registration {
namespace {

std::vector<std::string> position_choices() {
  std::vector<std::string> c{"from_header"};
  for (const auto& n : patient_position_names()) c.push_back(n);
  return c;
}

class PatientToTable final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.PatientToTable",
               "Maps DICOM patient coordinates (LPS mm) to the MR table top ('patient' -> "
               "'mr_table'). The scanner reports patient coordinates for the Patient Position "
               "(0018,5100) the operator entered, so the rotation to the table's axes follows "
               "from it: HFS identity; FFS L->-x, H->-z; HFP L->-x, P->-y; FFP P->-y, H->-z; "
               "HFDL L->+y (down), P->-x; HFDR L->-y, P->+x; FFDL L->+y, P->+x, H->-z; FFDR "
               "L->-y, P->-x, H->-z (table axes: +x the table's left and +z its head end for a "
               "head-first supine patient, +y down into the table). Then the table offset: where "
               "the DICOM patient origin (the scanner's isocentre at acquisition) lies on the "
               "table top, from a calibration file's 'mr_scanner' -> 'mr_table' transform and/or "
               "the table_offset param (both apply: calibration first). Emits one transform per "
               "input volume.")
        .input("volume", "Volume",
               "the MRI volume whose header gives the Patient Position (used when "
               "patient_position is from_header)")
        .output("transform", "Transform", "patient -> MR table top, frames 'patient' -> 'mr_table'")
        .param(ParamDecl::choice("patient_position", "from_header", position_choices(),
                                 "the patient's position on the MR table: from_header reads "
                                 "(0018,5100) from the volume; or one of the DICOM terms"))
        .param(ParamDecl::vec3("table_offset", {0, 0, 0},
                               "translation added after the rotation (and calibration), in table "
                               "axes: where the DICOM patient origin lies on the table top")
                   .with_unit("mm"))
        .param(ParamDecl::path("calibration", "",
                               "optional calibration file (graphs/calibration/ format) with a "
                               "rigid transform 'mr_scanner' -> 'mr_table' (the table position at "
                               "acquisition); empty = none"));
  }

  void configure(const Params& p) override {
    position_ = p.get_enum("patient_position");
    offset_ = p.get_vec3("table_offset");
    const auto cal = p.get_path("calibration");
    if (!cal.empty()) {
      const CalibrationFile f = read_calibration_file(cal);
      scanner_to_table_ = f.require("mr_scanner", kFrameMrTable).matrix;
      calibration_info_ = cal.string() + " (dated " + f.date + ")";
    }
  }

  void process(Context& ctx) override {
    const auto vol = ctx.in<Volume>("volume");
    std::string term = position_;
    if (term == "from_header") {
      term = vol->cine.patient_position;
      if (term.empty())
        throw std::invalid_argument(
            "node '" + ctx.node_id() +
            "': param patient_position is from_header but the input volume has no Patient "
            "Position (0018,5100); expected one of HFS, FFS, HFP, FFP, HFDL, HFDR, FFDL, FFDR — "
            "set patient_position explicitly");
    }
    const auto pos = patient_position_from_string(term);
    if (!pos) {
      std::string list;
      for (const auto& n : patient_position_names()) list += (list.empty() ? "" : ", ") + n;
      throw std::invalid_argument("node '" + ctx.node_id() + "': Patient Position (0018,5100) " +
                                  "of the input volume: expected one of " + list + ", found \"" +
                                  term + "\" (set patient_position explicitly to override)");
    }
    Transform t = patient_to_table_transform(*pos, {0, 0, 0});
    t.matrix = Mat4::translation(offset_) * scanner_to_table_ * t.matrix;
    if (!reported_) {
      std::ostringstream os;
      os << "patient position " << to_string(*pos)
         << (position_ == "from_header" ? " (from the header)" : " (from the param)");
      if (!calibration_info_.empty()) os << ", table calibration " << calibration_info_;
      ctx.info(os.str());
      reported_ = true;
    }
    ctx.emit("transform", std::make_shared<const Transform>(std::move(t)));
  }

 private:
  std::string position_ = "from_header";
  Vec3 offset_{};
  Mat4 scanner_to_table_ = Mat4::identity();
  std::string calibration_info_;
  bool reported_ = false;
};
CATHFLOW_REGISTER_NODE(PatientToTable);

}  // namespace
}  // namespace cathflow::registration
