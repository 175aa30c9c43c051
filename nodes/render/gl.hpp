// nodes/render/gl.hpp — the one GL helper module of nodes/render: offscreen contexts, shader
// programs, framebuffers, read-back into Image2D, and a 2-D canvas (filled rectangles, lines,
// text in a built-in 5x7 bitmap font) in pixel coordinates.
//
// Context choice. Offscreen render nodes (Overlay, MeshView, SliceView) use an EGL context on
// Mesa's surfaceless platform (EGL_PLATFORM_SURFACELESS_MESA; llvmpipe when there is no GPU):
// no X server and no window are needed, and unlike GLFW an EGL context may be created on any
// thread. TBB runs process() on any worker thread, so each call makes the node's context current
// (OffscreenContext::Current, RAII) and releases it on return; nodes are serial, so one context is
// current on one thread at a time. render.Window alone uses GLFW (a visible window), see
// window_node.cpp. All drawing code below takes "the current context", so the editor may call it
// with its own GLFW/ImGui context current.
//
// Everything here needs OpenGL 3.3 (core profile is enough). Functions are called directly
// (GL_GLEXT_PROTOTYPES, libGL/libOpenGL export them on Linux): no loader.
#pragma once

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/types/image.hpp"

namespace cathflow::render {

/// Runs `f` on the render module's one GL thread and waits for it; an exception thrown by `f`
/// is rethrown here. Offscreen nodes do all their GL work (context creation, drawing, read-back,
/// destruction) through this: TBB may call process() on any worker, and worker threads that
/// touched EGL crashed in their thread-exit destructors (a double free in the EGL/GL per-thread
/// state) at the end of runs. The GL thread is started on first use and lives as long as the
/// process (it is never joined, so it never runs those destructors). Calls from the GL thread
/// itself run inline.
void run_on_gl_thread(const std::function<void()>& f);

/// Throws std::runtime_error("<what>: GL error 0x....") when glGetError() reports one.
void check_gl(const char* what);

/// An offscreen OpenGL 3.3 core context (EGL, surfaceless). Creation throws std::runtime_error
/// with the EGL error when no such context can be made.
class OffscreenContext {
 public:
  OffscreenContext();
  ~OffscreenContext();
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;

  /// Makes the context current on the calling thread for the guard's lifetime.
  class Current {
   public:
    explicit Current(OffscreenContext& c);
    ~Current();
    Current(const Current&) = delete;
    Current& operator=(const Current&) = delete;

   private:
    OffscreenContext& c_;
  };
  /// "llvmpipe (LLVM 15.0.6, 256 bits) | 4.5 (Core Profile) Mesa 22.3.6" (needs the context
  /// current).
  static std::string renderer_string();

 private:
  void* display_ = nullptr;
  void* context_ = nullptr;
};

/// A linked vertex + fragment shader program. Compile/link errors throw with the GLSL log.
class Program {
 public:
  Program() = default;
  Program(std::string_view vertex_src, std::string_view fragment_src, std::string_view name);
  ~Program();
  Program(Program&& o) noexcept;
  Program& operator=(Program&& o) noexcept;
  GLuint id() const { return id_; }
  void use() const { glUseProgram(id_); }
  GLint uniform(const char* name) const { return glGetUniformLocation(id_, name); }

 private:
  GLuint id_ = 0;
};

/// A framebuffer with an RGBA8 colour texture and, optionally, a 24-bit depth/8-bit stencil
/// renderbuffer. Resizes on demand.
class Framebuffer {
 public:
  Framebuffer() = default;
  ~Framebuffer();
  Framebuffer(const Framebuffer&) = delete;
  Framebuffer& operator=(const Framebuffer&) = delete;
  /// (Re)creates the attachments when the size or format changes. `format`: GL_RGBA8 or GL_R8.
  void ensure(int width, int height, bool depth = true, GLenum format = GL_RGBA8);
  void bind() const;  // binds for drawing and sets the viewport
  GLuint fbo() const { return fbo_; }
  GLuint color_texture() const { return color_; }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  GLuint fbo_ = 0, color_ = 0, depth_ = 0;
  int w_ = 0, h_ = 0;
  bool has_depth_ = false;
  GLenum format_ = 0;
};

/// Reads the bound framebuffer (width x height from (0,0)) into an 8-bit RGB image, top row
/// first (GL's bottom-up rows are flipped).
Image2D read_rgb(int width, int height);

/// RGBA colour, components 0..1.
using Rgba = std::array<float, 4>;

/// Parses "#rrggbb" or "#rrggbbaa" (or "r,g,b" with 0..255 components). Throws
/// std::invalid_argument naming `what` with what was found.
Rgba parse_color(const std::string& s, const std::string& what);

/// Immediate 2-D drawing in pixel coordinates of a width x height target: x right, y down,
/// (0,0) the top-left corner of the top-left pixel (so pixel (i,j) covers [i,i+1) x [j,j+1)).
/// Shapes are collected by add_*() and drawn with one draw call by flush(), blended over what
/// is there. Needs a current context; create one per context.
class Canvas2D {
 public:
  Canvas2D();
  ~Canvas2D();
  Canvas2D(const Canvas2D&) = delete;
  Canvas2D& operator=(const Canvas2D&) = delete;

  void rect(float x0, float y0, float x1, float y1, const Rgba& c);
  /// A line segment `width` pixels wide (a quad around the segment).
  void line(float x0, float y0, float x1, float y1, float width, const Rgba& c);
  /// A connected line strip.
  void polyline(const std::vector<std::array<float, 2>>& pts, float width, const Rgba& c);
  /// Text in the built-in 5x7 font, `scale` screen pixels per font pixel; (x, y) is the top-left
  /// corner. Characters outside ASCII 32..126 draw as '?'. Returns the width drawn, in pixels.
  float text(float x, float y, std::string_view s, float scale, const Rgba& c);
  static float text_width(std::string_view s, float scale) {
    return static_cast<float>(s.size()) * 6.0f * scale;
  }
  static float text_height(float scale) { return 8.0f * scale; }
  /// Text on a filled box with a margin of `scale` pixels.
  void label(float x, float y, std::string_view s, float scale, const Rgba& fg, const Rgba& bg);

  /// Draws everything collected onto the currently bound framebuffer of size width x height
  /// (viewport set by the caller) and clears the batch.
  void flush(int width, int height);

 private:
  struct Vertex {
    float x, y, r, g, b, a;
  };
  std::vector<Vertex> verts_;
  Program prog_;
  GLuint vao_ = 0, vbo_ = 0;
  std::size_t vbo_capacity_ = 0;
};

/// A fullscreen triangle drawn with the given program (no vertex attributes: the vertex shader
/// uses gl_VertexID, see kFullscreenVertexShader). Creates its own empty VAO.
class FullscreenPass {
 public:
  FullscreenPass();
  ~FullscreenPass();
  FullscreenPass(const FullscreenPass&) = delete;
  FullscreenPass& operator=(const FullscreenPass&) = delete;
  void draw() const;

 private:
  GLuint vao_ = 0;
};
/// Vertex shader for FullscreenPass: out vec2 uv, (0,0) bottom-left, (1,1) top-right.
extern const char* const kFullscreenVertexShader;

}  // namespace cathflow::render
