// nodes/render/overlay.cpp — the X-ray overlay renderer (see overlay.hpp for the projection
// convention): frame texture with window/level, phase meshes uploaded once per series, the three
// mesh modes, and the 2-D annotations.
#include "nodes/render/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace cathflow::render {
namespace {

const char* const kFrameFs = R"(#version 330 core
uniform sampler2D frame;
uniform int height;
uniform float lo, hi;
uniform int invert;
out vec4 frag;
void main() {
  ivec2 q = ivec2(gl_FragCoord.xy);
  ivec2 sz = textureSize(frame, 0);
  ivec2 t = ivec2(q.x, height - 1 - q.y);
  t = clamp(t, ivec2(0), sz - 1);
  float v = texelFetch(frame, t, 0).r * 65535.0;
  float g = clamp((v - lo) / max(hi - lo, 1e-6), 0.0, 1.0);
  if (invert != 0) g = 1.0 - g;
  frag = vec4(g, g, g, 1.0);
})";

const char* const kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 clip;
out vec3 p;
out vec3 n;
void main() {
  p = pos;
  n = nrm;
  gl_Position = clip * vec4(pos, 1.0);
})";

const char* const kSurfaceFs = R"(#version 330 core
uniform vec3 eye;
uniform vec4 color;
in vec3 p;
in vec3 n;
out vec4 frag;
void main() {
  float l = length(n);
  float d = l > 0.0 ? abs(dot(n / l, normalize(eye - p))) : 1.0;
  frag = vec4(color.rgb * (0.3 + 0.7 * d), color.a);
})";

const char* const kMaskFs = R"(#version 330 core
out vec4 frag;
void main() { frag = vec4(1.0); })";

const char* const kOutlineFs = R"(#version 330 core
uniform sampler2D mask;
uniform int radius;
uniform vec4 color;
out vec4 frag;
float m(ivec2 q, ivec2 sz) { return texelFetch(mask, clamp(q, ivec2(0), sz - 1), 0).r; }
void main() {
  ivec2 q = ivec2(gl_FragCoord.xy);
  ivec2 sz = textureSize(mask, 0);
  if (m(q, sz) < 0.5) discard;
  bool edge = false;
  for (int k = 1; k <= radius; ++k) {
    edge = edge || m(q + ivec2(k, 0), sz) < 0.5 || m(q - ivec2(k, 0), sz) < 0.5 ||
           m(q + ivec2(0, k), sz) < 0.5 || m(q - ivec2(0, k), sz) < 0.5;
  }
  if (!edge) discard;
  frag = color;
})";

std::array<double, 4> row(const Projection& p, int r) {
  return {p.P[r * 4], p.P[r * 4 + 1], p.P[r * 4 + 2], p.P[r * 4 + 3]};
}
double w_of(const Projection& p, const Vec3& x) {
  return p.P[8] * x.x + p.P[9] * x.y + p.P[10] * x.z + p.P[11];
}

}  // namespace

std::array<float, 16> projection_to_clip(const Projection& p, double near_mm, double far_mm) {
  if (p.width <= 0 || p.height <= 0)
    throw std::invalid_argument("projection: expected a detector size > 0, found " +
                                std::to_string(p.width) + "x" + std::to_string(p.height));
  const double W = p.width, H = p.height;
  const auto r0 = row(p, 0), r1 = row(p, 1), r2 = row(p, 2);
  const double A = (far_mm + near_mm) / (far_mm - near_mm);
  const double B = -2.0 * far_mm * near_mm / (far_mm - near_mm);
  std::array<double, 4> rx{}, ry{}, rz{}, rw{};
  for (int c = 0; c < 4; ++c) {
    rx[c] = 2.0 / W * r0[c] + (1.0 / W - 1.0) * r2[c];
    ry[c] = -2.0 / H * r1[c] + (1.0 - 1.0 / H) * r2[c];
    rz[c] = A * r2[c] + (c == 3 ? B : 0.0);
    rw[c] = r2[c];
  }
  std::array<float, 16> m{};
  for (int c = 0; c < 4; ++c) {
    m[c * 4 + 0] = static_cast<float>(rx[c]);
    m[c * 4 + 1] = static_cast<float>(ry[c]);
    m[c * 4 + 2] = static_cast<float>(rz[c]);
    m[c * 4 + 3] = static_cast<float>(rw[c]);
  }
  return m;
}

Vec3 projection_centre(const Projection& p) {
  // Solve M C = -p4 with M the left 3x3 block (Cramer's rule).
  const auto& P = p.P;
  const double a = P[0], b = P[1], c = P[2], d = P[4], e = P[5], f = P[6], g = P[8], h = P[9],
               i = P[10];
  const double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
  if (std::abs(det) < 1e-300) throw std::invalid_argument("projection: singular 3x3 block");
  const double r0 = -P[3], r1 = -P[7], r2 = -P[11];
  const double x = (r0 * (e * i - f * h) - b * (r1 * i - f * r2) + c * (r1 * h - e * r2)) / det;
  const double y = (a * (r1 * i - f * r2) - r0 * (d * i - f * g) + c * (d * r2 - r1 * g)) / det;
  const double z = (a * (e * r2 - r1 * h) - b * (d * r2 - r1 * g) + r0 * (d * h - e * g)) / det;
  return {x, y, z};
}

OverlayMode overlay_mode_from_string(const std::string& s) {
  if (s == "surface") return OverlayMode::Surface;
  if (s == "wireframe") return OverlayMode::Wireframe;
  if (s == "outline") return OverlayMode::Outline;
  if (s == "surface_outline") return OverlayMode::SurfaceOutline;
  throw std::invalid_argument(
      "overlay mode: expected surface, wireframe, outline or surface_outline, found \"" + s + "\"");
}

// ---------------------------------------------------------------------------------------------

MeshBuffers::MeshBuffers() = default;
MeshBuffers::~MeshBuffers() {
  clear();
}

void MeshBuffers::clear() {
  for (auto& g : meshes_) {
    glDeleteBuffers(1, &g.vbo);
    glDeleteBuffers(1, &g.ibo);
    glDeleteVertexArrays(1, &g.vao);
  }
  meshes_.clear();
  any_ = false;
}

void MeshBuffers::add(const Mesh& m, std::size_t phase) {
  const std::size_t nv = m.vertices.size();
  std::vector<Vec3> normals(nv);
  std::vector<std::uint32_t> idx;
  idx.reserve(m.triangles.size() * 3);
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const auto& tri = m.triangles[t];
    for (auto k : tri)
      if (k >= nv)
        throw std::runtime_error("mesh of phase " + std::to_string(phase) + ": triangle " +
                                 std::to_string(t) + " uses vertex " + std::to_string(k) +
                                 ", but the mesh has " + std::to_string(nv) + " vertices");
    const Vec3 n =
        cross(m.vertices[tri[1]] - m.vertices[tri[0]], m.vertices[tri[2]] - m.vertices[tri[0]]);
    for (auto k : tri) normals[k] += n;
    idx.insert(idx.end(), tri.begin(), tri.end());
  }
  std::vector<float> data;
  data.reserve(nv * 6);
  for (std::size_t v = 0; v < nv; ++v) {
    const Vec3& p = m.vertices[v];
    const double l = norm(normals[v]);
    const Vec3 n = l > 0 ? normals[v] / l : Vec3{0, 0, 0};
    for (double x : {p.x, p.y, p.z, n.x, n.y, n.z}) data.push_back(static_cast<float>(x));
    if (!any_) {
      lo_ = hi_ = p;
      any_ = true;
    }
    lo_ = {std::min(lo_.x, p.x), std::min(lo_.y, p.y), std::min(lo_.z, p.z)};
    hi_ = {std::max(hi_.x, p.x), std::max(hi_.y, p.y), std::max(hi_.z, p.z)};
  }
  Gpu g;
  glGenVertexArrays(1, &g.vao);
  glGenBuffers(1, &g.vbo);
  glGenBuffers(1, &g.ibo);
  glBindVertexArray(g.vao);
  glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * sizeof(float)), data.data(),
               GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float),
                        reinterpret_cast<void*>(3 * sizeof(float)));
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(idx.size() * sizeof(std::uint32_t)),
               idx.data(), GL_STATIC_DRAW);
  glBindVertexArray(0);
  g.count = static_cast<GLsizei>(idx.size());
  meshes_.push_back(g);
}

void MeshBuffers::upload(const MeshSeries& s) {
  clear();
  for (std::size_t i = 0; i < s.phases.size(); ++i) {
    if (!s.phases[i])
      throw std::runtime_error("mesh series: phase " + std::to_string(i) + " has no mesh");
    add(*s.phases[i], i);
  }
  ++uploads_;
  check_gl("mesh upload");
}

void MeshBuffers::upload(const Mesh& m) {
  clear();
  add(m, 0);
  ++uploads_;
  check_gl("mesh upload");
}

void MeshBuffers::draw(std::size_t phase) const {
  const Gpu& g = meshes_.at(phase);
  glBindVertexArray(g.vao);
  glDrawElements(GL_TRIANGLES, g.count, GL_UNSIGNED_INT, nullptr);
  glBindVertexArray(0);
}

// ---------------------------------------------------------------------------------------------

OverlayRenderer::OverlayRenderer()
    : frame_prog_(kFullscreenVertexShader, kFrameFs, "overlay frame"),
      surface_prog_(kMeshVs, kSurfaceFs, "overlay surface"),
      mask_prog_(kMeshVs, kMaskFs, "overlay mask"),
      outline_prog_(kFullscreenVertexShader, kOutlineFs, "overlay outline") {}

OverlayRenderer::~OverlayRenderer() {
  if (frame_tex_) glDeleteTextures(1, &frame_tex_);
}

void OverlayRenderer::set_series(std::shared_ptr<const MeshSeries> s) {
  if (s == series_) return;
  if (s) meshes_.upload(*s);
  series_ = std::move(s);
}

bool OverlayRenderer::mesh_clip(const Projection& p0, std::array<float, 16>& clip, Vec3& eye,
                                std::vector<std::string>& warnings) const {
  Projection p = p0;
  const Vec3 lo = meshes_.lo(), hi = meshes_.hi();
  const Vec3 centre = (lo + hi) * 0.5;
  if (w_of(p, centre) < 0)
    for (double& x : p.P) x = -x;
  double wmin = std::numeric_limits<double>::max(), wmax = -wmin;
  for (int k = 0; k < 8; ++k) {
    const Vec3 c{k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z};
    const double w = w_of(p, c);
    wmin = std::min(wmin, w);
    wmax = std::max(wmax, w);
  }
  if (wmax <= 0) {
    warnings.push_back("the mesh is behind the X-ray source: nothing to draw");
    return false;
  }
  const double far_mm = wmax * 1.05 + 1.0;
  const double near_mm = std::max(wmin * 0.95 - 1.0, far_mm * 1e-4);
  if (wmin <= near_mm) warnings.push_back("part of the mesh lies behind the X-ray source");
  clip = projection_to_clip(p, near_mm, far_mm);
  eye = projection_centre(p);
  return true;
}

void OverlayRenderer::draw_frame(const XrayFrame& f, const OverlayStyle& s) {
  if (!frame_tex_) glGenTextures(1, &frame_tex_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, frame_tex_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 2);
  if (tex_w_ != f.width || tex_h_ != f.height) {
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R16, f.width, f.height, 0, GL_RED, GL_UNSIGNED_SHORT,
                 f.pixels.data());
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    tex_w_ = f.width;
    tex_h_ = f.height;
  } else {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, f.width, f.height, GL_RED, GL_UNSIGNED_SHORT,
                    f.pixels.data());
  }
  double window = s.window, level = s.level;
  if (window <= 0) {
    window = std::ldexp(1.0, f.bits);
    level = window / 2;
  }
  frame_prog_.use();
  glUniform1i(frame_prog_.uniform("frame"), 0);
  glUniform1i(frame_prog_.uniform("height"), f.height);
  glUniform1f(frame_prog_.uniform("lo"), static_cast<float>(level - window / 2));
  glUniform1f(frame_prog_.uniform("hi"), static_cast<float>(level + window / 2));
  glUniform1i(frame_prog_.uniform("invert"), s.invert ? 1 : 0);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  fullscreen_.draw();
}

void OverlayRenderer::draw_mesh(const std::array<float, 16>& clip, const Vec3& eye, int phase,
                                const OverlayStyle& s, int width, int height) {
  GLint prev_fbo = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &prev_fbo);
  const Rgba col{s.color[0], s.color[1], s.color[2], std::clamp(s.opacity, 0.0f, 1.0f)};
  glDisable(GL_CULL_FACE);
  if (s.mode == OverlayMode::Surface || s.mode == OverlayMode::SurfaceOutline) {
    surface_prog_.use();
    glUniformMatrix4fv(surface_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glUniform3f(surface_prog_.uniform("eye"), static_cast<float>(eye.x), static_cast<float>(eye.y),
                static_cast<float>(eye.z));
    glUniform4fv(surface_prog_.uniform("color"), 1, col.data());
    glClear(GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    // Pass 1: depth only, so pass 2 blends the front-most surface once per pixel.
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    meshes_.draw(static_cast<std::size_t>(phase));
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDepthFunc(GL_EQUAL);
    glDepthMask(GL_FALSE);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    meshes_.draw(static_cast<std::size_t>(phase));
    glDisable(GL_BLEND);
    glDepthMask(GL_TRUE);
    glDepthFunc(GL_LESS);
    glDisable(GL_DEPTH_TEST);
  }
  if (s.mode == OverlayMode::Wireframe) {
    surface_prog_.use();
    glUniformMatrix4fv(surface_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glUniform3f(surface_prog_.uniform("eye"), static_cast<float>(eye.x), static_cast<float>(eye.y),
                static_cast<float>(eye.z));
    glUniform4fv(surface_prog_.uniform("color"), 1, col.data());
    glDisable(GL_DEPTH_TEST);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glPolygonMode(GL_FRONT_AND_BACK, GL_LINE);
    meshes_.draw(static_cast<std::size_t>(phase));
    glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
    glDisable(GL_BLEND);
  }
  if (s.mode == OverlayMode::Outline || s.mode == OverlayMode::SurfaceOutline) {
    mask_fb_.ensure(width, height, false, GL_R8);
    mask_fb_.bind();
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT);
    mask_prog_.use();
    glUniformMatrix4fv(mask_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glDisable(GL_DEPTH_TEST);
    meshes_.draw(static_cast<std::size_t>(phase));
    glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(prev_fbo));
    glViewport(0, 0, width, height);
    outline_prog_.use();
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, mask_fb_.color_texture());
    glUniform1i(outline_prog_.uniform("mask"), 0);
    glUniform1i(outline_prog_.uniform("radius"), std::clamp(s.line_width, 1, 8));
    const Rgba oc{s.color[0], s.color[1], s.color[2],
                  s.mode == OverlayMode::Outline ? std::max(col[3], 0.9f) : 1.0f};
    glUniform4fv(outline_prog_.uniform("color"), 1, oc.data());
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    fullscreen_.draw();
    glDisable(GL_BLEND);
  }
  check_gl("overlay mesh");
}

std::vector<std::string> OverlayRenderer::draw(const XrayFrame& frame, const Projection* projection,
                                               int phase, const OverlayStyle& style,
                                               const EcgStrip* ecg, const OverlayText& text) {
  std::vector<std::string> warnings;
  if (frame.width <= 0 || frame.height <= 0 ||
      frame.pixels.size() != static_cast<std::size_t>(frame.width) * frame.height)
    throw std::runtime_error("frame: expected " + std::to_string(frame.width) + "x" +
                             std::to_string(frame.height) + " pixels, found " +
                             std::to_string(frame.pixels.size()));
  if (frame.bits != 8 && frame.bits != 16)
    throw std::runtime_error("frame: expected 8 or 16 bits, found " + std::to_string(frame.bits));
  draw_frame(frame, style);
  if (projection && series_ && phase >= 0 && static_cast<std::size_t>(phase) < meshes_.size()) {
    Projection p = *projection;
    if (p.width <= 0 || p.height <= 0) {
      p.width = frame.width;
      p.height = frame.height;
    }
    std::array<float, 16> clip{};
    Vec3 eye;
    if (mesh_clip(p, clip, eye, warnings))
      draw_mesh(clip, eye, phase, style, frame.width, frame.height);
  }
  draw_annotations(frame.width, frame.height, ecg, text);
  check_gl("overlay");
  return warnings;
}

Image2D OverlayRenderer::render(const XrayFrame& frame, const Projection* projection, int phase,
                                const OverlayStyle& style, const EcgStrip* ecg,
                                const OverlayText& text,
                                std::vector<std::string>* geometry_warnings) {
  target_.ensure(frame.width, frame.height, true, GL_RGBA8);
  target_.bind();
  auto w = draw(frame, projection, phase, style, ecg, text);
  if (geometry_warnings) *geometry_warnings = std::move(w);
  return read_rgb(frame.width, frame.height);
}

Image2D OverlayRenderer::render_mask(const Projection& projection, int phase, int width,
                                     int height) {
  Image2D img;
  img.width = width;
  img.height = height;
  img.channels = 1;
  img.pixels.assign(static_cast<std::size_t>(width) * height, 0);
  mask_fb_.ensure(width, height, false, GL_R8);
  mask_fb_.bind();
  glClearColor(0, 0, 0, 0);
  glClear(GL_COLOR_BUFFER_BIT);
  Projection p = projection;
  if (p.width <= 0 || p.height <= 0) {
    p.width = width;
    p.height = height;
  }
  std::array<float, 16> clip{};
  Vec3 eye;
  std::vector<std::string> warnings;
  if (series_ && phase >= 0 && static_cast<std::size_t>(phase) < meshes_.size() &&
      mesh_clip(p, clip, eye, warnings)) {
    mask_prog_.use();
    glUniformMatrix4fv(mask_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    meshes_.draw(static_cast<std::size_t>(phase));
  }
  std::vector<std::uint8_t> tmp(img.pixels.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RED, GL_UNSIGNED_BYTE, tmp.data());
  check_gl("render_mask");
  for (int y = 0; y < height; ++y)
    std::memcpy(img.pixels.data() + static_cast<std::size_t>(y) * width,
                tmp.data() + static_cast<std::size_t>(height - 1 - y) * width, width);
  return img;
}

void OverlayRenderer::draw_annotations(int W, int H, const EcgStrip* ecg, const OverlayText& text) {
  const float s = std::max(1.0f, std::round(static_cast<float>(H) / 340.0f));
  const Rgba white{1, 1, 1, 1}, shade{0, 0, 0, 0.55f}, red{0.85f, 0.05f, 0.05f, 0.9f},
      green{0.3f, 1.0f, 0.4f, 1.0f}, yellow{1.0f, 0.85f, 0.1f, 1.0f};
  float bottom = static_cast<float>(H);
  if (ecg && ecg->sample_rate_hz > 0 && ecg->window_s > 0) {
    const float sh = std::max(40.0f, 0.16f * H);
    const float y0 = H - sh, y1 = static_cast<float>(H);
    bottom = y0;
    canvas_.rect(0, y0, static_cast<float>(W), y1, shade);
    const float x0 = 4 * s, x1 = W - 4 * s;
    const double t0 = ecg->now_s - ecg->window_s;
    auto xt = [&](double t) {
      return static_cast<float>(x0 + (x1 - x0) * (t - t0) / ecg->window_s);
    };
    // Visible samples and their range.
    float vmin = std::numeric_limits<float>::max(), vmax = -vmin;
    const double dt = 1.0 / ecg->sample_rate_hz;
    std::size_t i0 = 0;
    if (t0 > ecg->t_first_s) i0 = static_cast<std::size_t>((t0 - ecg->t_first_s) / dt);
    for (std::size_t i = i0; i < ecg->mv.size(); ++i) {
      const double t = ecg->t_first_s + i * dt;
      if (t > ecg->now_s) break;
      if (std::isfinite(ecg->mv[i])) {
        vmin = std::min(vmin, ecg->mv[i]);
        vmax = std::max(vmax, ecg->mv[i]);
      }
    }
    const float ty = y0 + 2 * s + Canvas2D::text_height(s);  // trace area below the caption
    const float by = y1 - 3 * s;
    if (vmax >= vmin) {
      float mid = 0.5f * (vmin + vmax), half = std::max(0.5f * (vmax - vmin), 0.25f) * 1.1f;
      auto yv = [&](float v) { return by - (by - ty) * (v - (mid - half)) / (2 * half); };
      std::vector<std::array<float, 2>> run;
      auto flush_run = [&] {
        if (run.size() > 1) canvas_.polyline(run, std::max(1.0f, s * 0.7f), green);
        run.clear();
      };
      for (std::size_t i = i0; i < ecg->mv.size(); ++i) {
        const double t = ecg->t_first_s + i * dt;
        if (t > ecg->now_s) break;
        if (t < t0) continue;
        if (!std::isfinite(ecg->mv[i])) {
          flush_run();
          continue;
        }
        run.push_back({xt(t), yv(ecg->mv[i])});
      }
      flush_run();
    }
    for (double r : ecg->rpeak_times_s) {
      if (r < t0 || r > ecg->now_s) continue;
      const float x = xt(r);
      canvas_.line(x, ty, x, by, std::max(1.0f, s * 0.6f), yellow);
      canvas_.rect(x - 2 * s, ty - s, x + 2 * s, ty + s, yellow);
    }
    const float xc = xt(ecg->now_s);
    canvas_.line(xc, y0, xc, y1, std::max(1.0f, s * 0.6f), white);
    std::string cap = "ECG";
    if (!ecg->lead.empty()) cap += " " + ecg->lead;
    if (ecg->rpeak_times_s.size() >= 2) {
      const double rr =
          ecg->rpeak_times_s.back() - ecg->rpeak_times_s[ecg->rpeak_times_s.size() - 2];
      if (rr > 0) {
        char b[48];
        std::snprintf(b, sizeof b, "  HR %.0f/MIN", 60.0 / rr);
        cap += b;
      }
    }
    canvas_.text(x0, y0 + s, cap, s, white);
  }
  if (!text.phase_caption.empty()) canvas_.label(3 * s, 3 * s, text.phase_caption, s, white, shade);
  float y = 3 * s;
  for (const auto& w : text.warnings) {
    float ws = s;  // a smaller font for a warning wider than the image
    while (ws > 1 && Canvas2D::text_width(w, ws) > W - 6 * ws) ws -= 1;
    const float tw = Canvas2D::text_width(w, ws);
    canvas_.label(std::max(3 * ws, (W - tw) / 2), y, w, ws, white, red);
    y += Canvas2D::text_height(ws) + 4 * ws;
  }
  float ly = bottom - 3 * s - Canvas2D::text_height(s);
  for (auto it = text.lines.rbegin(); it != text.lines.rend(); ++it) {
    canvas_.label(3 * s, ly, *it, s, white, shade);
    ly -= Canvas2D::text_height(s) + 3 * s;
  }
  canvas_.flush(W, H);
}

}  // namespace cathflow::render
