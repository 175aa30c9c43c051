// nodes/render/mesh_view.cpp — orbit-camera mesh viewer (see mesh_view.hpp).
#include "nodes/render/mesh_view.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cathflow::render {
namespace {

const char* const kVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 vp;
out vec3 p;
out vec3 n;
void main() {
  p = pos;
  n = nrm;
  gl_Position = vp * vec4(pos, 1.0);
})";
const char* const kFs = R"(#version 330 core
uniform vec3 eye;
uniform vec4 color;
in vec3 p;
in vec3 n;
out vec4 frag;
void main() {
  vec3 v = normalize(eye - p);
  float l = length(n);
  vec3 nn = l > 0.0 ? n / l : v;
  if (dot(nn, v) < 0.0) nn = -nn;
  float d = max(dot(nn, v), 0.0);
  vec3 h = normalize(v + vec3(0.0, 0.0, 0.6));
  float spec = pow(max(dot(nn, normalize(h)), 0.0), 40.0);
  frag = vec4(color.rgb * (0.25 + 0.75 * d) + vec3(0.25 * spec), color.a);
})";

constexpr double kPi = 3.14159265358979323846;

}  // namespace

std::array<float, 16> orbit_view_projection(const OrbitCamera& cam, const Vec3& centre,
                                            double radius, double aspect, Vec3* eye_out) {
  const double az = cam.azimuth_deg * kPi / 180, el = cam.elevation_deg * kPi / 180;
  const Vec3 dir{std::cos(el) * std::sin(az), -std::cos(el) * std::cos(az), std::sin(el)};
  const double fov = std::clamp(cam.fov_deg, 5.0, 120.0) * kPi / 180;
  const double r = std::max(radius, 1e-6);
  const double fit = r / std::sin(0.5 * std::min(fov, fov * aspect));
  const double dist = fit * std::max(cam.distance, 0.05);
  const Vec3 eye = centre + dir * dist;
  if (eye_out) *eye_out = eye;
  // Look-at with +z up (falls back to +y when looking straight down the z axis).
  const Vec3 f = normalized(centre - eye);
  Vec3 up{0, 0, 1};
  if (std::abs(dot(f, up)) > 0.999) up = {0, -1, 0};
  const Vec3 s = normalized(cross(f, up));
  const Vec3 u = cross(s, f);
  const double n = std::max(dist - 1.5 * r, dist * 0.01), fa = dist + 1.5 * r;
  const double t = 1.0 / std::tan(fov / 2);
  // rows of P * V
  double V[4][4] = {{s.x, s.y, s.z, -dot(s, eye)},
                    {u.x, u.y, u.z, -dot(u, eye)},
                    {-f.x, -f.y, -f.z, dot(f, eye)},
                    {0, 0, 0, 1}};
  double P[4][4] = {{t / aspect, 0, 0, 0},
                    {0, t, 0, 0},
                    {0, 0, -(fa + n) / (fa - n), -2 * fa * n / (fa - n)},
                    {0, 0, -1, 0}};
  std::array<float, 16> m{};
  for (int r0 = 0; r0 < 4; ++r0)
    for (int c = 0; c < 4; ++c) {
      double x = 0;
      for (int k = 0; k < 4; ++k) x += P[r0][k] * V[k][c];
      m[c * 4 + r0] = static_cast<float>(x);
    }
  return m;
}

MeshViewRenderer::MeshViewRenderer() : prog_(kVs, kFs, "mesh view") {}

void MeshViewRenderer::set_series(std::shared_ptr<const MeshSeries> s) {
  if (!s || s.get() == shown_) return;
  meshes_.upload(*s);
  shown_ = s.get();
  keep_ = s;
}

void MeshViewRenderer::set_mesh(std::shared_ptr<const Mesh> m) {
  if (!m || m.get() == shown_) return;
  meshes_.upload(*m);
  shown_ = m.get();
  keep_ = m;
}

void MeshViewRenderer::draw(int x, int y, int w, int h, int phase, const OrbitCamera& cam,
                            const MeshViewStyle& style, const std::string& caption) {
  glViewport(x, y, w, h);
  glEnable(GL_SCISSOR_TEST);
  glScissor(x, y, w, h);
  glClearColor(style.background[0], style.background[1], style.background[2], 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glDisable(GL_SCISSOR_TEST);
  if (phase >= 0 && static_cast<std::size_t>(phase) < meshes_.size()) {
    const Vec3 c = (meshes_.lo() + meshes_.hi()) * 0.5;
    const double r = 0.5 * norm(meshes_.hi() - meshes_.lo());
    Vec3 eye;
    const auto vp = orbit_view_projection(cam, c, r, static_cast<double>(w) / h, &eye);
    prog_.use();
    glUniformMatrix4fv(prog_.uniform("vp"), 1, GL_FALSE, vp.data());
    glUniform3f(prog_.uniform("eye"), static_cast<float>(eye.x), static_cast<float>(eye.y),
                static_cast<float>(eye.z));
    glUniform4fv(prog_.uniform("color"), 1, style.color.data());
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDisable(GL_BLEND);
    if (style.edges) {
      glEnable(GL_POLYGON_OFFSET_FILL);
      glPolygonOffset(1.0f, 1.0f);
    }
    meshes_.draw(static_cast<std::size_t>(phase));
    if (style.edges) {
      glDisable(GL_POLYGON_OFFSET_FILL);
      const Rgba ec{style.color[0] * 0.35f, style.color[1] * 0.35f, style.color[2] * 0.35f, 1};
      glUniform4fv(prog_.uniform("color"), 1, ec.data());
      glPolygonMode(GL_FRONT_AND_BACK, GL_LINE);
      meshes_.draw(static_cast<std::size_t>(phase));
      glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
    }
    glDisable(GL_DEPTH_TEST);
  }
  if (style.caption && !caption.empty()) {
    const float s = std::max(1.0f, std::round(static_cast<float>(h) / 200.0f));
    canvas_.text(3 * s, 3 * s, caption, s, {1, 1, 1, 1});
    canvas_.flush(w, h);
  }
  check_gl("mesh view");
}

Image2D MeshViewRenderer::render(int w, int h, int phase, const OrbitCamera& cam,
                                 const MeshViewStyle& style, const std::string& caption) {
  target_.ensure(w, h, true, GL_RGBA8);
  target_.bind();
  draw(0, 0, w, h, phase, cam, style, caption);
  return read_rgb(w, h);
}

Image2D MeshViewRenderer::render_montage(int tile_w, int tile_h, int columns,
                                         const OrbitCamera& cam, const MeshViewStyle& style) {
  const int n = static_cast<int>(std::max<std::size_t>(meshes_.size(), 1));
  columns = std::clamp(columns, 1, n);
  const int rows = (n + columns - 1) / columns;
  const int W = tile_w * columns, H = tile_h * rows;
  target_.ensure(W, H, true, GL_RGBA8);
  target_.bind();
  glClearColor(style.background[0], style.background[1], style.background[2], 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  for (int k = 0; k < static_cast<int>(meshes_.size()); ++k) {
    const int col = k % columns, row = k / columns;
    draw(col * tile_w, H - (row + 1) * tile_h, tile_w, tile_h, k, cam, style, "");
  }
  // Captions over the whole image (canvas coordinates are top-down).
  glViewport(0, 0, W, H);
  const float s = std::max(1.0f, std::round(static_cast<float>(tile_h) / 160.0f));
  for (int k = 0; k < static_cast<int>(meshes_.size()); ++k) {
    const int col = k % columns, row = k / columns;
    canvas_.text(col * tile_w + 3 * s, row * tile_h + 3 * s, "PHASE " + std::to_string(k), s,
                 {1, 1, 1, 1});
  }
  canvas_.flush(W, H);
  return read_rgb(W, H);
}

}  // namespace cathflow::render
