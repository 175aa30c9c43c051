// registration.CArmProjection — the C-arm's 3x4 projection (isocentre frame -> detector pixels)
// from positioner angles, distances and detector geometry given as params or read from an XA
// DICOM file's tags. Conventions in carm.hpp (DICOM PS3.3 C.8.7.5).
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/registration/frames.hpp"
#include "nodes/registration/xa_dicom.hpp"

namespace cathflow::registration {
namespace {

class CArmProjection final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.CArmProjection",
               "Emits, once, the projection of an isocentric C-arm from frame 'carm' (origin at "
               "the isocentre, axes of the X-ray table: for a head-first supine patient +x the "
               "patient's left, +y posterior, +z head) to detector pixels (u right, v down, (0,0) "
               "the centre of the first pixel). Angles follow DICOM PS3.3 C.8.7.5 (XA "
               "Positioner) and give the detector's position: Positioner Primary Angle "
               "(0018,1510) in the transaxial plane, 0 = detector above the chest (AP), +90 = at "
               "the patient's left (LAO +), -90 = at the right (RAO -); Positioner Secondary "
               "Angle (0018,1511) in the sagittal plane, +90 = toward the head (cranial +), "
               "-90 = toward the feet (caudal -); the secondary axis turns with the primary. "
               "Isocentre-to-detector direction d = (sin a cos b, -cos a cos b, sin b); the "
               "source lies at -SOD d. The image is seen from the detector side (at AP the "
               "patient's left is on the image's right, the head at the top). With dicom_file "
               "set, the angles, Distance Source to Detector (0018,1110), Distance Source to "
               "Isocenter (0018,9402) (or Distance Source to Patient (0018,1111), an "
               "approximation), Imager Pixel Spacing (0018,1164) (row spacing first) and "
               "Rows/Columns come from the file; tags it lacks take the params' values and are "
               "listed in a warning.")
        .source()
        .output("projection", "Projection", "3x4 projection from frame 'carm' to detector pixels")
        .param(ParamDecl::path("dicom_file", "",
                               "optional XA DICOM file whose positioner and detector tags give the "
                               "geometry; empty = use the params below"))
        .param(ParamDecl::real("primary_angle", 0, "Positioner Primary Angle: LAO +, RAO -")
                   .range(-180, 180)
                   .with_unit("deg"))
        .param(
            ParamDecl::real("secondary_angle", 0, "Positioner Secondary Angle: cranial +, caudal -")
                .range(-90, 90)
                .with_unit("deg"))
        .param(ParamDecl::real("source_to_image", 1200, "source to detector centre distance (SID)")
                   .range(1, 5000)
                   .with_unit("mm"))
        .param(ParamDecl::real("source_to_isocentre", 800,
                               "source to isocentre distance (SOD); must be less than SID")
                   .range(1, 5000)
                   .with_unit("mm"))
        .param(ParamDecl::real("pixel_spacing_u", 0.2, "detector pixel size along u (columns)")
                   .range(1e-4, 10)
                   .with_unit("mm"))
        .param(ParamDecl::real("pixel_spacing_v", 0.2, "detector pixel size along v (rows)")
                   .range(1e-4, 10)
                   .with_unit("mm"))
        .param(
            ParamDecl::integer("width", 1024, "detector columns").range(1, 65535).with_unit("px"))
        .param(ParamDecl::integer("height", 1024, "detector rows").range(1, 65535).with_unit("px"))
        .param(ParamDecl::real("principal_point_u", -1,
                               "principal point u (where the central ray meets the detector); "
                               "negative = the image centre (width - 1) / 2")
                   .range(-1, 65535)
                   .with_unit("px"))
        .param(ParamDecl::real("principal_point_v", -1,
                               "principal point v; negative = the image centre (height - 1) / 2")
                   .range(-1, 65535)
                   .with_unit("px"))
        .param(ParamDecl::string("frame", kFrameCarm,
                                 "name of the projection's source frame (normally 'carm')"));
  }

  void configure(const Params& p) override {
    CArmGeometry g;
    g.primary_angle_deg = p.get_float("primary_angle");
    g.secondary_angle_deg = p.get_float("secondary_angle");
    g.source_to_image_mm = p.get_float("source_to_image");
    g.source_to_isocentre_mm = p.get_float("source_to_isocentre");
    g.pixel_spacing_mm = {p.get_float("pixel_spacing_u"), p.get_float("pixel_spacing_v")};
    g.width = static_cast<int>(p.get_int("width"));
    g.height = static_cast<int>(p.get_int("height"));
    const double pu = p.get_float("principal_point_u"), pv = p.get_float("principal_point_v");
    if (pu >= 0 || pv >= 0) {
      const auto c = g.principal_point_or_centre();
      g.principal_point = std::array<double, 2>{pu >= 0 ? pu : c[0], pv >= 0 ? pv : c[1]};
    }
    const auto file = p.get_path("dicom_file");
    if (!file.empty()) {
      const XaGeometryRead r = read_xa_geometry(file, g);
      g = r.geometry;
      info_ = file.string() + ": ";
      for (std::size_t i = 0; i < r.from_file.size(); ++i)
        info_ += (i ? "; " : "") + r.from_file[i];
      if (!r.defaulted.empty()) {
        warning_ = file.string() + " lacks some geometry tags; param values used: ";
        for (std::size_t i = 0; i < r.defaulted.size(); ++i)
          warning_ += (i ? "; " : "") + r.defaulted[i];
      }
    } else {
      const auto problems = geometry_problems(g);
      if (!problems.empty()) {
        std::string msg = "the C-arm params are inconsistent:";
        for (const auto& s : problems) msg += " " + s + ";";
        throw std::invalid_argument(msg);
      }
    }
    const std::string frame = p.get_string("frame");
    if (frame.empty())
      throw std::invalid_argument("param frame: expected a frame name, found \"\"");
    projection_ = carm_projection(g, frame);
    info_ += (info_.empty() ? "" : " -> ") + describe(g);
  }

  bool generate(Context& ctx) override {
    ctx.info(info_);
    if (!warning_.empty()) ctx.warn(warning_);
    ctx.emit("projection", std::make_shared<const Projection>(projection_));
    return false;
  }

 private:
  Projection projection_;
  std::string info_, warning_;
};
CATHFLOW_REGISTER_NODE(CArmProjection);

}  // namespace
}  // namespace cathflow::registration
