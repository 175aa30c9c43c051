// nodes/meshing/surface_common.hpp — what meshing.MarchingCubes and meshing.DelaunaySurface
// share: their input ports and field params (declared once, so both document them the same
// way), reading those params, and building the field a phase is meshed from.
#pragma once

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"
#include "nodes/meshing/marching_cubes.hpp"

namespace cathflow::meshing {

inline NodeDecl&& with_surface_inputs(NodeDecl&& d) {
  return std::move(d)
      .input("labels", "LabelVolume", "segmentation of one phase (e.g. segmentation.Components)")
      .input(InputDecl{"image", "Volume",
                       "optional: the image the labels were thresholded from (matched by "
                       "sequence number); with field = auto or image, vertices are placed where "
                       "its grey values cross the threshold level, for sub-voxel accuracy",
                       InputPolicy::Queue, true})
      .output("mesh", "Mesh",
              "closed, outward-oriented triangle mesh in patient mm, with the phase's index "
              "and trigger time")
      .param(
          ParamDecl::integer("label", 0, "label to mesh; 0 = every non-zero label").range(0, 255))
      .param(ParamDecl::choice(
          "field", "auto", {"auto", "mask", "image"},
          "what is meshed. mask: the label indicator at 0.5 (optionally smoothed). image: the "
          "image input at the labels' threshold level, clamped so the mask decides which voxels "
          "are inside (same topology as the mask, vertices from grey values). auto: image when "
          "the image input is connected and the labels carry their threshold level, else mask"))
      .param(ParamDecl::real("sigma", 0.0,
                             "Gaussian smoothing of the field, standard deviation in mm along "
                             "every axis (sigma / spacing voxels); 0 = none")
                 .range(0, 20)
                 .with_unit("mm"))
      .param(ParamDecl::real("max_slice_spacing", 0.0,
                             "mask field: slices farther apart are first linearly interpolated "
                             "to at most this spacing so smoothing acts across thick slices; "
                             "0 = never")
                 .range(0, 50)
                 .with_unit("mm"))
      .param(ParamDecl::boolean("preserve_volume", true,
                                "mask field, smoothed: pick the iso value that keeps the label's "
                                "voxel volume instead of 0.5 (smoothing shrinks convex shapes)"));
}

struct SurfaceParams {
  FieldOptions field;
  std::string mode = "auto";
};

inline SurfaceParams read_surface_params(const Params& p) {
  SurfaceParams s;
  s.field.label = static_cast<int>(p.get_int("label"));
  s.field.sigma_mm = p.get_float("sigma");
  s.field.max_slice_spacing_mm = p.get_float("max_slice_spacing");
  s.field.preserve_volume = p.get_bool("preserve_volume");
  s.mode = p.get_enum("field");
  return s;
}

inline std::string phase_text(const CineInfo& c) {
  return "phase " + std::to_string(c.phase_index) + " of " + std::to_string(c.phase_count);
}

/// The field of the firing's phase; errors name the node's phase and what is wrong.
inline SurfaceField surface_field_for(Context& ctx, const SurfaceParams& sp,
                                      const LabelVolume& labels, std::string& how) {
  std::shared_ptr<const Volume> image;
  if (ctx.has_input("image")) image = ctx.in<Volume>("image");
  bool use_image = false;
  if (sp.mode == "image") {
    if (!image)
      throw std::runtime_error(phase_text(labels.cine) +
                               ": param 'field' is 'image' but input 'image' is not connected");
    if (!std::isfinite(labels.source_level))
      throw std::runtime_error(phase_text(labels.cine) +
                               ": param 'field' is 'image' but the labels carry no threshold "
                               "level (they do not come from segmentation.Threshold)");
    use_image = true;
  } else if (sp.mode == "auto") {
    use_image = image && std::isfinite(labels.source_level);
  }
  try {
    if (use_image) {
      how = "image field at level " + std::to_string(labels.source_level);
      return make_surface_field(labels, sp.field, image.get(), labels.source_level);
    }
    how = "mask field";
    return make_surface_field(labels, sp.field);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(phase_text(labels.cine) + ": " + e.what());
  }
}

inline void stamp_phase(Mesh& m, const CineInfo& c) {
  m.phase_index = c.phase_index;
  m.phase_count = c.phase_count;
  m.trigger_time_ms = c.trigger_time_ms;
  m.nominal_interval_ms = c.nominal_interval_ms;
}

}  // namespace cathflow::meshing
