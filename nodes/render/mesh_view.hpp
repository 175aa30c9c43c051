// nodes/render/mesh_view.hpp — a 3-D view of a mesh or mesh series (orbit camera, one phase or a
// montage of all phases), drawn into the current GL context. render.MeshView wraps it; the
// editor's 3-D viewer calls it with its own context current (draw() into its framebuffer).
//
// Camera: an orbit about the series' bounding-box centre (fixed over all phases, so the
// motion between phases shows). Azimuth turns about the patient's head-foot axis (+z in LPS),
// 0 = seen from the front (anterior, -y), +90 = from the patient's left (+x); elevation lifts
// the eye toward the head. Distance 1 frames the whole series' bounding sphere.
#pragma once

#include <memory>
#include <string>

#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/overlay.hpp"

namespace cathflow::render {

struct OrbitCamera {
  double azimuth_deg = 30;    // about +z (head), 0 = anterior view
  double elevation_deg = 20;  // toward the head
  double distance = 1.0;      // 1 = the bounding sphere fills the view; > 1 further away
  double fov_deg = 30;        // vertical field of view
};

struct MeshViewStyle {
  Rgba color{0.85f, 0.3f, 0.25f, 1.0f};
  Rgba background{0.08f, 0.09f, 0.11f, 1.0f};
  bool edges = false;  // draw the triangle edges over the surface
  bool caption = true;
};

/// The column-major view-projection matrix and eye position of an orbit camera looking at the
/// sphere (centre, radius) with the given aspect ratio (width / height).
std::array<float, 16> orbit_view_projection(const OrbitCamera& cam, const Vec3& centre,
                                            double radius, double aspect, Vec3* eye = nullptr);

class MeshViewRenderer {
 public:
  MeshViewRenderer();  // needs a current context
  MeshViewRenderer(const MeshViewRenderer&) = delete;
  MeshViewRenderer& operator=(const MeshViewRenderer&) = delete;

  /// Uploads once per distinct object (a Mesh is shown as a one-phase series).
  void set_series(std::shared_ptr<const MeshSeries> s);
  void set_mesh(std::shared_ptr<const Mesh> m);
  std::size_t phases() const { return meshes_.size(); }

  /// Draws phase `phase` into the bound framebuffer's viewport rectangle (x, y, w, h in GL
  /// window coordinates, bottom-left origin), clearing it to the background first.
  void draw(int x, int y, int w, int h, int phase, const OrbitCamera& cam,
            const MeshViewStyle& style, const std::string& caption);
  /// Offscreen: one phase as an RGB image.
  Image2D render(int w, int h, int phase, const OrbitCamera& cam, const MeshViewStyle& style,
                 const std::string& caption = "");
  /// Offscreen: all phases as a grid of `columns` tiles of tile_w x tile_h, each captioned
  /// "PHASE k" (like a figure of the phase series).
  Image2D render_montage(int tile_w, int tile_h, int columns, const OrbitCamera& cam,
                         const MeshViewStyle& style);

 private:
  MeshBuffers meshes_;
  const void* shown_ = nullptr;
  std::shared_ptr<const void> keep_;
  Program prog_;
  Canvas2D canvas_;
  Framebuffer target_;
};

}  // namespace cathflow::render
