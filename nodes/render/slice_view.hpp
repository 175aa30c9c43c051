// nodes/render/slice_view.hpp — one slice of a volume with window/level, label outlines and
// contours drawn on it, into the current GL context. render.SliceView wraps it; the editor's
// slice viewer calls it with its own context current.
//
// Slice axes (index space of the volume): axis "k" shows slice k with columns i to the right
// and rows j down (the acquisition's own image, as DICOM viewers show it); axis "j" shows i to
// the right and k up; axis "i" shows j to the right and k up. Pixels are square in mm: the
// output pixel is `pixel_mm` (0 = the slice's finest spacing).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/types/contour.hpp"
#include "core/types/image.hpp"
#include "core/types/volume.hpp"
#include "nodes/render/gl.hpp"

namespace cathflow::render {

struct SliceViewStyle {
  char axis = 'k';    // 'i', 'j' or 'k'
  int slice = -1;     // index along the axis, -1 = the middle
  double window = 0;  // image units; <= 0: the slice's min..max
  double level = 0;
  double pixel_mm = 0;  // output pixel size, 0 = the finest in-plane spacing
  int outline_px = 1;   // label outline thickness
  Rgba contour_color{0.2f, 0.9f, 1.0f, 1.0f};
  bool caption = true;
};

/// A slice as a 2-D grid: size, mm per sample, and the index -> (u, v) mapping.
struct SliceGeometry {
  int nu = 0, nv = 0;
  double su = 1, sv = 1;  // mm per sample along u and v
  int out_w = 0, out_h = 0;
};
SliceGeometry slice_geometry(const VolumeGeometry& g, const SliceViewStyle& s);

class SliceViewRenderer {
 public:
  SliceViewRenderer();  // needs a current context
  ~SliceViewRenderer();
  SliceViewRenderer(const SliceViewRenderer&) = delete;
  SliceViewRenderer& operator=(const SliceViewRenderer&) = delete;

  /// Renders into the bound framebuffer, whose size must be slice_geometry(...).out_w x out_h
  /// of the volume (or of the labels when there is no volume). Any of the three may be null.
  void draw(const Volume* volume, const LabelVolume* labels, const ContourStack* contours,
            const SliceViewStyle& style);
  /// Offscreen: the slice view as an RGB image.
  Image2D render(const Volume* volume, const LabelVolume* labels, const ContourStack* contours,
                 const SliceViewStyle& style);

 private:
  Program image_prog_, label_prog_;
  FullscreenPass fullscreen_;
  Canvas2D canvas_;
  GLuint image_tex_ = 0, label_tex_ = 0;
  Framebuffer target_;
};

}  // namespace cathflow::render
