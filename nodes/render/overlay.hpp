// nodes/render/overlay.hpp — drawing the X-ray overlay: the frame as a texture with window/level,
// the phase mesh through the registration's 3x4 projection (translucent surface, wireframe or
// silhouette outline), an ECG strip with R-peak markers and the current phase, and warnings.
// render.Overlay wraps this; the editor may call it with its own context current.
//
// Projection to GL. core's Projection maps a point X to pixels u = P0.X / P2.X, v = P1.X / P2.X
// with u right, v down and (0,0) the centre of the first pixel, for a detector of
// Projection::width x height pixels; the frame is taken to cover that whole detector (a binned
// frame of another size is scaled). The GL clip matrix is
//   x_clip = (2/W) P0 + (1/W - 1) P2,  y_clip = -(2/H) P1 + (1 - 1/H) P2,  w_clip = P2,
//   z_clip = A P2 + B e4 (A, B mapping depth [near, far] to [-1, 1]),
// so the GL pixel whose centre is at window coordinates (u + 0.5, H - 0.5 - v) is image pixel
// (u, v): a vertex lands exactly where Projection::project() puts it, and read_rgb() (which flips
// GL's bottom-up rows) returns the image top row first. P is negated when its w is negative in
// front of the source (P and -P are the same projection).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "nodes/render/gl.hpp"

namespace cathflow::render {

/// The column-major GL clip matrix of a projection (see the file comment), for a depth range
/// [near_mm, far_mm] along the projection's w.
std::array<float, 16> projection_to_clip(const Projection& p, double near_mm, double far_mm);

/// The X-ray source (camera centre) of a projection: the point with P (X, 1) = 0.
Vec3 projection_centre(const Projection& p);

/// Triangle meshes on the GPU: one vertex/index buffer pair per mesh (per phase), with
/// area-weighted vertex normals; uploaded once, drawn by index. Each phase also gets an index
/// buffer of its distinct edges (for wireframes: each edge drawn once, however many triangles
/// share it) and a topology check: whether the mesh is closed and consistently oriented, and
/// which way (for back-face culling that leaves the picture unchanged).
class MeshBuffers {
 public:
  MeshBuffers();
  ~MeshBuffers();
  MeshBuffers(const MeshBuffers&) = delete;
  MeshBuffers& operator=(const MeshBuffers&) = delete;
  /// Replaces the buffers by those of the series' phases. Throws when a triangle indexes a
  /// vertex that does not exist (naming the phase and triangle).
  void upload(const MeshSeries& s);
  void upload(const Mesh& m);  // a single mesh: one "phase"
  std::size_t size() const { return meshes_.size(); }
  /// Binds the phase's vertex array (attribute 0 position, 1 normal) and draws its triangles.
  void draw(std::size_t phase) const;
  std::size_t triangles(std::size_t phase) const { return meshes_.at(phase).count / 3; }

  /// Distinct edges of a phase, grouped by how many triangles share them (2 in a closed
  /// manifold mesh; 1 on a boundary; more where the mesh is not manifold).
  struct EdgeGroup {
    int shared_by = 0;
    GLsizei first = 0, count = 0;  // in indices (2 per edge)
  };
  const std::vector<EdgeGroup>& edge_groups(std::size_t phase) const {
    return meshes_.at(phase).edge_groups;
  }
  /// Draws one group of the phase's edges as GL_LINES (attributes as draw()).
  void draw_edges(std::size_t phase, const EdgeGroup& g) const;
  std::size_t edges(std::size_t phase) const;

  /// +1: the phase's mesh is closed (every edge shared by exactly two triangles that traverse
  /// it in opposite directions, no degenerate triangle) with its triangles wound
  /// counter-clockwise seen from outside (positive signed volume); -1: closed, wound the other
  /// way; 0: not closed or not consistently oriented (no culling may be assumed).
  int closed_orientation(std::size_t phase) const { return meshes_.at(phase).orientation; }

  /// Axis-aligned bounds of all phases (mm), for depth ranges and cameras.
  Vec3 lo() const { return lo_; }
  Vec3 hi() const { return hi_; }
  std::uint64_t uploads() const { return uploads_; }

  struct Scratch;  // working memory of an upload (overlay.cpp)

 private:
  struct Gpu {
    GLuint vao = 0, vbo = 0, ibo = 0;
    GLsizei count = 0;
    GLuint edge_vao = 0, edge_ibo = 0;
    std::vector<EdgeGroup> edge_groups;
    int orientation = 0;
  };
  void clear();
  void add(const Mesh& m, std::size_t phase, Scratch& scratch);
  std::vector<Gpu> meshes_;
  Vec3 lo_{0, 0, 0}, hi_{0, 0, 0};
  bool any_ = false;
  std::uint64_t uploads_ = 0;
};

enum class OverlayMode { Surface, Wireframe, Outline, SurfaceOutline };
/// "surface", "wireframe", "outline", "surface_outline".
OverlayMode overlay_mode_from_string(const std::string& s);

struct OverlayStyle {
  OverlayMode mode = OverlayMode::Surface;
  Rgba color{1.0f, 0.35f, 0.25f, 1.0f};  // mesh colour (alpha ignored: see opacity)
  float opacity = 0.4f;                  // 0..1
  int line_width = 2;                    // outline thickness in pixels (1..8)
  // Window/level in the frame's raw units; window <= 0: the frame's whole bit range.
  double window = 0, level = 0;
  bool invert = false;  // draw high values dark
};

/// An ECG trace to draw as a strip at the bottom of the image.
struct EcgStrip {
  std::vector<float> mv;              // samples, millivolts; NaN = gap (not received)
  double t_first_s = 0;               // run-clock time of mv[0]
  double sample_rate_hz = 0;          // > 0
  std::vector<double> rpeak_times_s;  // R-peaks to mark
  double now_s = 0;                   // the frame's time: the strip's right edge and cursor
  double window_s = 4;                // seconds shown
  std::string lead;                   // shown on the strip
};

/// Text drawn on the image: the phase caption (top left), warnings (red boxes, top centre),
/// free lines (bottom left above the strip).
struct OverlayText {
  std::string phase_caption;  // e.g. "PHASE 7/20  35%"
  std::vector<std::string> warnings;
  std::vector<std::string> lines;
};

/// Wall time of each pass of the last frame drawn with profiling on (OverlayRenderer::
/// set_profiling): every pass ends in glFinish(), so a figure includes the rasterisation of that
/// pass by the driver's threads. Profiling serialises the passes and so slows the frame a little;
/// it is for benchmarks and diagnosis, off by default.
struct OverlayPassTimes {
  double frame_ms = 0;        // frame texture upload + window/level pass
  double mesh_ms = 0;         // the phase mesh in the chosen mode
  double annotations_ms = 0;  // ECG strip, caption, warnings
  double readback_ms = 0;     // glReadPixels + row flip into the Image2D (render() only)
};

/// Draws overlays into the current context. Create it with the context current; keep one per
/// context. Not thread-safe (one context, one thread at a time).
class OverlayRenderer {
 public:
  OverlayRenderer();
  ~OverlayRenderer();
  OverlayRenderer(const OverlayRenderer&) = delete;
  OverlayRenderer& operator=(const OverlayRenderer&) = delete;

  /// Uploads the series' meshes (once per distinct series object: calling it again with the
  /// same pointer does nothing).
  void set_series(std::shared_ptr<const MeshSeries> s);
  const MeshBuffers& meshes() const { return meshes_; }

  /// Draws the frame, the mesh of `phase` (none when < 0 or no series/projection) and the
  /// annotations into the bound framebuffer, which must be frame.width x frame.height.
  /// Returns warnings about the geometry (mesh behind the source ...), empty when none.
  std::vector<std::string> draw(const XrayFrame& frame, const Projection* projection, int phase,
                                const OverlayStyle& style, const EcgStrip* ecg,
                                const OverlayText& text);

  /// Offscreen convenience: renders into an internal framebuffer and reads it back as RGB.
  Image2D render(const XrayFrame& frame, const Projection* projection, int phase,
                 const OverlayStyle& style, const EcgStrip* ecg, const OverlayText& text,
                 std::vector<std::string>* geometry_warnings = nullptr);

  /// Renders only the silhouette mask of `phase` (255 inside, 0 outside) as a 1-channel image
  /// of width x height, top row first: what the outline mode outlines (for tests).
  Image2D render_mask(const Projection& projection, int phase, int width, int height);

  /// Draws only the 2-D annotations (ECG strip, caption, warnings) over the bound framebuffer.
  void draw_annotations(int width, int height, const EcgStrip* ecg, const OverlayText& text);

  /// Per-pass timing (see OverlayPassTimes); off by default.
  void set_profiling(bool on) { profiling_ = on; }
  const OverlayPassTimes& pass_times() const { return times_; }
  /// The same passes in CPU time of the whole process (all threads, the driver's included): a
  /// measure of the work that a loaded machine does not blur as much as wall time.
  const OverlayPassTimes& pass_cpu_times() const { return cpu_times_; }

 private:
  // `whole`: set to whether the whole mesh lies in front of the near plane (nothing clipped).
  bool mesh_clip(const Projection& p, std::array<float, 16>& clip, Vec3& eye,
                 std::vector<std::string>& warnings, bool* whole = nullptr) const;
  void draw_frame(const XrayFrame& f, const OverlayStyle& s);
  void draw_mesh(const std::array<float, 16>& clip, const Vec3& eye, int phase,
                 const OverlayStyle& s, int width, int height, bool whole);

  std::shared_ptr<const MeshSeries> series_;
  MeshBuffers meshes_;
  Program frame_prog_, surface_prog_, mask_prog_, outline_prog_;
  FullscreenPass fullscreen_;
  Canvas2D canvas_;
  GLuint frame_tex_ = 0;
  int tex_w_ = 0, tex_h_ = 0;
  Framebuffer target_, mask_fb_;
  bool profiling_ = false;
  OverlayPassTimes times_, cpu_times_;
};

}  // namespace cathflow::render
