// nodes/render/gl.cpp — EGL offscreen contexts, shader programs, framebuffers, read-back and
// the 2-D canvas with its built-in 5x7 bitmap font (see gl.hpp).
#include "nodes/render/gl.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <future>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace cathflow::render {
namespace {

std::string hex(unsigned v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04x", v);
  return b;
}

// One EGL display for the process (surfaceless Mesa platform), initialised once.
EGLDisplay shared_display() {
  static std::once_flag once;
  static EGLDisplay display = EGL_NO_DISPLAY;
  static std::string error;
  std::call_once(once, [] {
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    EGLDisplay d = EGL_NO_DISPLAY;
    if (get_platform_display)
      d = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (d == EGL_NO_DISPLAY) d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (d == EGL_NO_DISPLAY || !eglInitialize(d, &major, &minor)) {
      error =
          "EGL: no display could be initialised (surfaceless Mesa platform or default), "
          "EGL error " +
          hex(static_cast<unsigned>(eglGetError())) +
          "; offscreen rendering needs Mesa's libEGL (package libegl-mesa0)";
      return;
    }
    display = d;
  });
  if (display == EGL_NO_DISPLAY) throw std::runtime_error(error);
  return display;
}

GLuint compile(GLenum type, std::string_view src, std::string_view name) {
  GLuint s = glCreateShader(type);
  const char* p = src.data();
  const GLint n = static_cast<GLint>(src.size());
  glShaderSource(s, 1, &p, &n);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096] = {0};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    throw std::runtime_error("shader '" + std::string(name) + "' (" +
                             (type == GL_VERTEX_SHADER ? "vertex" : "fragment") +
                             ") does not compile: " + log);
  }
  return s;
}

// Classic 5x7 font, ASCII 32..126: five columns per glyph, bit 0 the top row.
constexpr std::uint8_t kFont[95][5] = {
    {0x00, 0x00, 0x00, 0x00, 0x00}, {0x00, 0x00, 0x5F, 0x00, 0x00}, {0x00, 0x07, 0x00, 0x07, 0x00},
    {0x14, 0x7F, 0x14, 0x7F, 0x14}, {0x24, 0x2A, 0x7F, 0x2A, 0x12}, {0x23, 0x13, 0x08, 0x64, 0x62},
    {0x36, 0x49, 0x56, 0x20, 0x50}, {0x00, 0x08, 0x07, 0x03, 0x00}, {0x00, 0x1C, 0x22, 0x41, 0x00},
    {0x00, 0x41, 0x22, 0x1C, 0x00}, {0x2A, 0x1C, 0x7F, 0x1C, 0x2A}, {0x08, 0x08, 0x3E, 0x08, 0x08},
    {0x00, 0x80, 0x70, 0x30, 0x00}, {0x08, 0x08, 0x08, 0x08, 0x08}, {0x00, 0x00, 0x60, 0x60, 0x00},
    {0x20, 0x10, 0x08, 0x04, 0x02}, {0x3E, 0x51, 0x49, 0x45, 0x3E}, {0x00, 0x42, 0x7F, 0x40, 0x00},
    {0x72, 0x49, 0x49, 0x49, 0x46}, {0x21, 0x41, 0x49, 0x4D, 0x33}, {0x18, 0x14, 0x12, 0x7F, 0x10},
    {0x27, 0x45, 0x45, 0x45, 0x39}, {0x3C, 0x4A, 0x49, 0x49, 0x31}, {0x41, 0x21, 0x11, 0x09, 0x07},
    {0x36, 0x49, 0x49, 0x49, 0x36}, {0x46, 0x49, 0x49, 0x29, 0x1E}, {0x00, 0x00, 0x14, 0x00, 0x00},
    {0x00, 0x40, 0x34, 0x00, 0x00}, {0x00, 0x08, 0x14, 0x22, 0x41}, {0x14, 0x14, 0x14, 0x14, 0x14},
    {0x00, 0x41, 0x22, 0x14, 0x08}, {0x02, 0x01, 0x59, 0x09, 0x06}, {0x3E, 0x41, 0x5D, 0x59, 0x4E},
    {0x7C, 0x12, 0x11, 0x12, 0x7C}, {0x7F, 0x49, 0x49, 0x49, 0x36}, {0x3E, 0x41, 0x41, 0x41, 0x22},
    {0x7F, 0x41, 0x41, 0x41, 0x3E}, {0x7F, 0x49, 0x49, 0x49, 0x41}, {0x7F, 0x09, 0x09, 0x09, 0x01},
    {0x3E, 0x41, 0x41, 0x51, 0x73}, {0x7F, 0x08, 0x08, 0x08, 0x7F}, {0x00, 0x41, 0x7F, 0x41, 0x00},
    {0x20, 0x40, 0x41, 0x3F, 0x01}, {0x7F, 0x08, 0x14, 0x22, 0x41}, {0x7F, 0x40, 0x40, 0x40, 0x40},
    {0x7F, 0x02, 0x1C, 0x02, 0x7F}, {0x7F, 0x04, 0x08, 0x10, 0x7F}, {0x3E, 0x41, 0x41, 0x41, 0x3E},
    {0x7F, 0x09, 0x09, 0x09, 0x06}, {0x3E, 0x41, 0x51, 0x21, 0x5E}, {0x7F, 0x09, 0x19, 0x29, 0x46},
    {0x26, 0x49, 0x49, 0x49, 0x32}, {0x03, 0x01, 0x7F, 0x01, 0x03}, {0x3F, 0x40, 0x40, 0x40, 0x3F},
    {0x1F, 0x20, 0x40, 0x20, 0x1F}, {0x3F, 0x40, 0x38, 0x40, 0x3F}, {0x63, 0x14, 0x08, 0x14, 0x63},
    {0x03, 0x04, 0x78, 0x04, 0x03}, {0x61, 0x59, 0x49, 0x4D, 0x43}, {0x00, 0x7F, 0x41, 0x41, 0x41},
    {0x02, 0x04, 0x08, 0x10, 0x20}, {0x00, 0x41, 0x41, 0x41, 0x7F}, {0x04, 0x02, 0x01, 0x02, 0x04},
    {0x40, 0x40, 0x40, 0x40, 0x40}, {0x00, 0x03, 0x07, 0x08, 0x00}, {0x20, 0x54, 0x54, 0x78, 0x40},
    {0x7F, 0x28, 0x44, 0x44, 0x38}, {0x38, 0x44, 0x44, 0x44, 0x28}, {0x38, 0x44, 0x44, 0x28, 0x7F},
    {0x38, 0x54, 0x54, 0x54, 0x18}, {0x00, 0x08, 0x7E, 0x09, 0x02}, {0x18, 0xA4, 0xA4, 0x9C, 0x78},
    {0x7F, 0x08, 0x04, 0x04, 0x78}, {0x00, 0x44, 0x7D, 0x40, 0x00}, {0x20, 0x40, 0x40, 0x3D, 0x00},
    {0x7F, 0x10, 0x28, 0x44, 0x00}, {0x00, 0x41, 0x7F, 0x40, 0x00}, {0x7C, 0x04, 0x78, 0x04, 0x78},
    {0x7C, 0x08, 0x04, 0x04, 0x78}, {0x38, 0x44, 0x44, 0x44, 0x38}, {0xFC, 0x18, 0x24, 0x24, 0x18},
    {0x18, 0x24, 0x24, 0x18, 0xFC}, {0x7C, 0x08, 0x04, 0x04, 0x08}, {0x48, 0x54, 0x54, 0x54, 0x24},
    {0x04, 0x04, 0x3F, 0x44, 0x24}, {0x3C, 0x40, 0x40, 0x20, 0x7C}, {0x1C, 0x20, 0x40, 0x20, 0x1C},
    {0x3C, 0x40, 0x30, 0x40, 0x3C}, {0x44, 0x28, 0x10, 0x28, 0x44}, {0x4C, 0x90, 0x90, 0x90, 0x7C},
    {0x44, 0x64, 0x54, 0x4C, 0x44}, {0x00, 0x08, 0x36, 0x41, 0x00}, {0x00, 0x00, 0x77, 0x00, 0x00},
    {0x00, 0x41, 0x36, 0x08, 0x00}, {0x02, 0x01, 0x02, 0x04, 0x02}};

const char* const kCanvasVs = R"(#version 330 core
layout(location = 0) in vec2 pos;
layout(location = 1) in vec4 col;
uniform vec2 size;
out vec4 c;
void main() {
  c = col;
  gl_Position = vec4(2.0 * pos.x / size.x - 1.0, 1.0 - 2.0 * pos.y / size.y, 0.0, 1.0);
})";
const char* const kCanvasFs = R"(#version 330 core
in vec4 c;
out vec4 frag;
void main() { frag = c; })";

}  // namespace

const char* const kFullscreenVertexShader = R"(#version 330 core
out vec2 uv;
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  uv = p;
  gl_Position = vec4(2.0 * p - 1.0, 0.0, 1.0);
})";

void run_on_gl_thread(const std::function<void()>& f) {
  struct Worker {
    std::mutex m;
    std::condition_variable cv;
    std::deque<std::function<void()>> jobs;
    std::thread::id id;
  };
  static Worker* w = [] {
    auto* x = new Worker;  // never destroyed: the thread outlives static destruction
    std::thread t([x] {
      for (;;) {
        std::function<void()> job;
        {
          std::unique_lock<std::mutex> lk(x->m);
          x->cv.wait(lk, [&] { return !x->jobs.empty(); });
          job = std::move(x->jobs.front());
          x->jobs.pop_front();
        }
        job();
      }
    });
    x->id = t.get_id();
    t.detach();
    return x;
  }();
  if (std::this_thread::get_id() == w->id) {
    f();
    return;
  }
  std::promise<void> done;
  auto fut = done.get_future();
  {
    std::lock_guard<std::mutex> lk(w->m);
    w->jobs.push_back([&] {
      try {
        f();
        done.set_value();
      } catch (...) {
        done.set_exception(std::current_exception());
      }
    });
  }
  w->cv.notify_one();
  fut.get();
}

void check_gl(const char* what) {
  const GLenum e = glGetError();
  if (e != GL_NO_ERROR)
    throw std::runtime_error(std::string(what) + ": GL error " + hex(static_cast<unsigned>(e)));
}

// ---------------------------------------------------------------------------------------------

OffscreenContext::OffscreenContext() {
  EGLDisplay d = shared_display();
  display_ = d;
  const EGLint cfg_attr[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                             EGL_NONE};
  EGLConfig cfg = nullptr;
  EGLint n = 0;
  if (!eglChooseConfig(d, cfg_attr, &cfg, 1, &n) || n == 0) cfg = nullptr;  // configless
  if (!eglBindAPI(EGL_OPENGL_API))
    throw std::runtime_error("EGL: desktop OpenGL is not available (eglBindAPI failed, error " +
                             hex(static_cast<unsigned>(eglGetError())) + ")");
  const EGLint ctx_attr[] = {EGL_CONTEXT_MAJOR_VERSION,
                             3,
                             EGL_CONTEXT_MINOR_VERSION,
                             3,
                             EGL_CONTEXT_OPENGL_PROFILE_MASK,
                             EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                             EGL_NONE};
  context_ = eglCreateContext(d, cfg, EGL_NO_CONTEXT, ctx_attr);
  if (context_ == EGL_NO_CONTEXT)
    throw std::runtime_error("EGL: cannot create an OpenGL 3.3 core context (error " +
                             hex(static_cast<unsigned>(eglGetError())) + ")");
}

OffscreenContext::~OffscreenContext() {
  if (context_) eglDestroyContext(static_cast<EGLDisplay>(display_), context_);
}

OffscreenContext::Current::Current(OffscreenContext& c) : c_(c) {
  // The bound API is per thread (the default is OpenGL ES): bind desktop GL on this thread, which
  // may be another TBB worker than the one that created the context.
  eglBindAPI(EGL_OPENGL_API);
  if (!eglMakeCurrent(static_cast<EGLDisplay>(c.display_), EGL_NO_SURFACE, EGL_NO_SURFACE,
                      c.context_))
    throw std::runtime_error("EGL: cannot make the offscreen context current (error " +
                             hex(static_cast<unsigned>(eglGetError())) + ")");
}

OffscreenContext::Current::~Current() {
  glFlush();
  eglMakeCurrent(static_cast<EGLDisplay>(c_.display_), EGL_NO_SURFACE, EGL_NO_SURFACE,
                 EGL_NO_CONTEXT);
  // Free this thread's EGL state now: a worker thread that exits later with EGL state left
  // behind crashed in its thread-specific-data destructors (double free) at the end of a run.
  eglReleaseThread();
}

std::string OffscreenContext::renderer_string() {
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* v = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(r ? r : "?") + " | " + (v ? v : "?");
}

// ---------------------------------------------------------------------------------------------

Program::Program(std::string_view vs, std::string_view fs, std::string_view name) {
  GLuint v = compile(GL_VERTEX_SHADER, vs, name);
  GLuint f = 0;
  try {
    f = compile(GL_FRAGMENT_SHADER, fs, name);
  } catch (...) {
    glDeleteShader(v);
    throw;
  }
  id_ = glCreateProgram();
  glAttachShader(id_, v);
  glAttachShader(id_, f);
  glLinkProgram(id_);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(id_, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096] = {0};
    glGetProgramInfoLog(id_, sizeof log, nullptr, log);
    glDeleteProgram(id_);
    id_ = 0;
    throw std::runtime_error("shader program '" + std::string(name) + "' does not link: " + log);
  }
}
Program::~Program() {
  if (id_) glDeleteProgram(id_);
}
Program::Program(Program&& o) noexcept : id_(o.id_) {
  o.id_ = 0;
}
Program& Program::operator=(Program&& o) noexcept {
  if (this != &o) {
    if (id_) glDeleteProgram(id_);
    id_ = o.id_;
    o.id_ = 0;
  }
  return *this;
}

// ---------------------------------------------------------------------------------------------

Framebuffer::~Framebuffer() {
  if (fbo_) glDeleteFramebuffers(1, &fbo_);
  if (color_) glDeleteTextures(1, &color_);
  if (depth_) glDeleteRenderbuffers(1, &depth_);
}

void Framebuffer::ensure(int width, int height, bool depth, GLenum format) {
  if (width <= 0 || height <= 0)
    throw std::runtime_error("framebuffer: expected a positive size, found " +
                             std::to_string(width) + "x" + std::to_string(height));
  if (fbo_ && width == w_ && height == h_ && depth == has_depth_ && format == format_) return;
  if (!fbo_) glGenFramebuffers(1, &fbo_);
  if (!color_) glGenTextures(1, &color_);
  glBindTexture(GL_TEXTURE_2D, color_);
  glTexImage2D(GL_TEXTURE_2D, 0, static_cast<GLint>(format), width, height, 0,
               format == GL_R8 ? GL_RED : GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color_, 0);
  if (depth) {
    if (!depth_) glGenRenderbuffers(1, &depth_);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH24_STENCIL8, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, depth_);
  } else {
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, 0);
  }
  const GLenum st = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (st != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("framebuffer " + std::to_string(width) + "x" + std::to_string(height) +
                             " is incomplete (status " + hex(static_cast<unsigned>(st)) + ")");
  w_ = width;
  h_ = height;
  has_depth_ = depth;
  format_ = format;
  check_gl("framebuffer");
}

void Framebuffer::bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, w_, h_);
}

Image2D read_rgb(int width, int height) {
  Image2D img;
  img.width = width;
  img.height = height;
  img.channels = 3;
  const std::size_t row = static_cast<std::size_t>(width) * 3;
  // Straight into the image, then the rows flipped in place: no second frame-sized buffer (at
  // 1024 x 1024 a temporary costs a fresh 3 MB allocation per frame, whose page faults and
  // trimming were a large part of the frame time on llvmpipe).
  img.pixels.resize(row * height);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, img.pixels.data());
  check_gl("glReadPixels");
  for (int y = 0; y < height / 2; ++y) {
    std::uint8_t* a = img.pixels.data() + row * y;
    std::uint8_t* b = img.pixels.data() + row * (height - 1 - y);
    std::swap_ranges(a, a + row, b);
  }
  return img;
}

Rgba parse_color(const std::string& s, const std::string& what) {
  auto bad = [&] {
    return std::invalid_argument(what +
                                 ": expected a colour \"#rrggbb\", \"#rrggbbaa\" or "
                                 "\"r,g,b\" (0-255), found \"" +
                                 s + "\"");
  };
  Rgba c{0, 0, 0, 1};
  if (!s.empty() && s[0] == '#') {
    if (s.size() != 7 && s.size() != 9) throw bad();
    for (std::size_t i = 1; i < s.size(); ++i)
      if (!std::isxdigit(static_cast<unsigned char>(s[i]))) throw bad();
    for (std::size_t k = 0; k * 2 + 1 < s.size(); ++k)
      c[k] = static_cast<float>(std::stoi(s.substr(1 + 2 * k, 2), nullptr, 16)) / 255.0f;
    return c;
  }
  int r = 0, g = 0, b = 0;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%d,%d,%d%c", &r, &g, &b, &tail) != 3 || r < 0 || r > 255 || g < 0 ||
      g > 255 || b < 0 || b > 255)
    throw bad();
  return {r / 255.0f, g / 255.0f, b / 255.0f, 1.0f};
}

// ---------------------------------------------------------------------------------------------

Canvas2D::Canvas2D() : prog_(kCanvasVs, kCanvasFs, "canvas2d") {
  glGenVertexArrays(1, &vao_);
  glGenBuffers(1, &vbo_);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(Vertex), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, sizeof(Vertex),
                        reinterpret_cast<void*>(2 * sizeof(float)));
  glBindVertexArray(0);
}

Canvas2D::~Canvas2D() {
  if (vbo_) glDeleteBuffers(1, &vbo_);
  if (vao_) glDeleteVertexArrays(1, &vao_);
}

void Canvas2D::rect(float x0, float y0, float x1, float y1, const Rgba& c) {
  const Vertex a{x0, y0, c[0], c[1], c[2], c[3]}, b{x1, y0, c[0], c[1], c[2], c[3]},
      d{x1, y1, c[0], c[1], c[2], c[3]}, e{x0, y1, c[0], c[1], c[2], c[3]};
  verts_.insert(verts_.end(), {a, b, d, a, d, e});
}

void Canvas2D::line(float x0, float y0, float x1, float y1, float width, const Rgba& c) {
  float dx = x1 - x0, dy = y1 - y0;
  const float len = std::sqrt(dx * dx + dy * dy);
  if (len < 1e-6f) {
    rect(x0 - width / 2, y0 - width / 2, x0 + width / 2, y0 + width / 2, c);
    return;
  }
  // Square caps (half the width past each end), so joints of a polyline leave no gaps.
  const float ex = dx / len * width / 2, ey = dy / len * width / 2;
  x0 -= ex;
  y0 -= ey;
  x1 += ex;
  y1 += ey;
  const float nx = -dy / len * width / 2, ny = dx / len * width / 2;
  const Vertex a{x0 + nx, y0 + ny, c[0], c[1], c[2], c[3]},
      b{x1 + nx, y1 + ny, c[0], c[1], c[2], c[3]}, d{x1 - nx, y1 - ny, c[0], c[1], c[2], c[3]},
      e{x0 - nx, y0 - ny, c[0], c[1], c[2], c[3]};
  verts_.insert(verts_.end(), {a, b, d, a, d, e});
}

void Canvas2D::polyline(const std::vector<std::array<float, 2>>& pts, float width, const Rgba& c) {
  for (std::size_t i = 1; i < pts.size(); ++i)
    line(pts[i - 1][0], pts[i - 1][1], pts[i][0], pts[i][1], width, c);
}

float Canvas2D::text(float x, float y, std::string_view s, float scale, const Rgba& c) {
  float cx = x;
  for (char ch : s) {
    int g = static_cast<unsigned char>(ch);
    if (g < 32 || g > 126) g = '?';
    const std::uint8_t* cols = kFont[g - 32];
    for (int col = 0; col < 5; ++col)
      for (int row = 0; row < 8; ++row)
        if (cols[col] & (1u << row))
          rect(cx + col * scale, y + row * scale, cx + (col + 1) * scale, y + (row + 1) * scale, c);
    cx += 6 * scale;
  }
  return cx - x;
}

void Canvas2D::label(float x, float y, std::string_view s, float scale, const Rgba& fg,
                     const Rgba& bg) {
  rect(x - scale, y - scale, x + text_width(s, scale) + scale, y + text_height(scale) + scale, bg);
  text(x, y, s, scale, fg);
}

void Canvas2D::flush(int width, int height) {
  if (verts_.empty()) return;
  prog_.use();
  glUniform2f(prog_.uniform("size"), static_cast<float>(width), static_cast<float>(height));
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  const std::size_t bytes = verts_.size() * sizeof(Vertex);
  if (bytes > vbo_capacity_) {
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), verts_.data(), GL_STREAM_DRAW);
    vbo_capacity_ = bytes;
  } else {
    glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(bytes), verts_.data());
  }
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(verts_.size()));
  glDisable(GL_BLEND);
  glBindVertexArray(0);
  verts_.clear();
  check_gl("canvas2d");
}

FullscreenPass::FullscreenPass() {
  glGenVertexArrays(1, &vao_);
}
FullscreenPass::~FullscreenPass() {
  if (vao_) glDeleteVertexArrays(1, &vao_);
}
void FullscreenPass::draw() const {
  glBindVertexArray(vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
}

}  // namespace cathflow::render
