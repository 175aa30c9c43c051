// nodes/render/overlay.cpp — the X-ray overlay renderer (see overlay.hpp for the projection
// convention): frame texture with window/level, phase meshes uploaded once per series, the three
// mesh modes, and the 2-D annotations.
//
// Speed (llvmpipe, 1024 x 1024, 15,000-triangle meshes: bench/overlay). On a software
// rasteriser the cost is in fragments and in small triangles, so every mode draws no more than
// its picture needs, and looks as it did: closed, consistently oriented meshes cull the far side
// (the near side alone covers the silhouette and holds the front-most surface); the depth
// pre-pass uses a shader without varyings; the surface is lit per vertex (the meshes are fine
// enough that per-fragment lighting differed by at most 4/255 in the golden images); the
// wireframe draws each distinct edge once with the opacity its sharing triangles compounded;
// the outline's edge test runs only over the mesh's projected bounds; the frame pass samples
// with interpolated coordinates and a folded window/level; the read-back needs no second buffer.
#include "nodes/render/overlay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <limits>
#include <stdexcept>

namespace cathflow::render {
namespace {

const char* const kFrameFs = R"(#version 330 core
// The frame covers the target exactly (same size), so the interpolated uv of a pixel centre,
// ((x + 0.5) / W, (y + 0.5) / H), picks texel (x, H - 1 - y) with nearest filtering.
uniform sampler2D frame;
uniform float scale, offset;  // grey = raw * scale + offset, raw in 0..65535
uniform int invert;
in vec2 uv;
out vec4 frag;
void main() {
  float g = clamp(texture(frame, vec2(uv.x, 1.0 - uv.y)).r * scale + offset, 0.0, 1.0);
  if (invert != 0) g = 1.0 - g;
  frag = vec4(g, g, g, 1.0);
})";

const char* const kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 clip;
uniform vec3 eye;
out float shade;  // lit per vertex: abs(cos) of the normal to the source, 0.3 ambient
invariant gl_Position;  // the depth pre-pass and the colour pass must agree to the bit
void main() {
  float l = length(nrm);
  float d = l > 0.0 ? abs(dot(nrm / l, normalize(eye - pos))) : 1.0;
  shade = 0.3 + 0.7 * d;
  gl_Position = clip * vec4(pos, 1.0);
})";

const char* const kSurfaceFs = R"(#version 330 core
uniform vec4 color;
in float shade;
out vec4 frag;
void main() {
  frag = vec4(color.rgb * shade, color.a);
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
// Profiling: glFinish() and, since the last mark, the wall time and the process's CPU time (all
// threads: the driver's rasteriser threads included), in ms.
class PassClock {
 public:
  explicit PassClock(bool on) : on_(on) {
    if (on_) glFinish();
    now(t_, c_);
  }
  void mark(double& wall_ms, double& cpu_ms) {
    if (!on_) return;
    glFinish();
    std::chrono::steady_clock::time_point t;
    double c = 0;
    now(t, c);
    wall_ms = std::chrono::duration<double, std::milli>(t - t_).count();
    cpu_ms = c - c_;
    t_ = t;
    c_ = c;
  }

 private:
  static void now(std::chrono::steady_clock::time_point& t, double& cpu_ms) {
    t = std::chrono::steady_clock::now();
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    cpu_ms = ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  }
  bool on_;
  std::chrono::steady_clock::time_point t_;
  double c_ = 0;
};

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
    glDeleteBuffers(1, &g.edge_ibo);
    glDeleteVertexArrays(1, &g.vao);
    glDeleteVertexArrays(1, &g.edge_vao);
  }
  meshes_.clear();
  any_ = false;
}

namespace {

// The distinct edges of a triangle list grouped by the number of triangles sharing them, and
// whether the mesh is closed and consistently oriented (see MeshBuffers::closed_orientation).
struct Topology {
  std::vector<std::uint32_t> edge_indices;  // pairs, grouped by ascending sharing count
  std::vector<MeshBuffers::EdgeGroup> groups;
  bool closed_consistent = false;
};

}  // namespace

// Working memory of one upload, reused from phase to phase: fresh pages cost a fault each, which
// on a VM made up most of an upload's time.
struct MeshBuffers::Scratch {
  std::vector<Vec3> normals;
  std::vector<float> data;
  std::vector<std::uint32_t> start, cursor;
  std::vector<std::uint64_t> half;
  std::vector<std::vector<std::uint32_t>> by_count;  // [sharing count] -> edge index pairs
  Topology top;
};

namespace {

// Fills sc.top.
void topology(const std::vector<std::array<std::uint32_t, 3>>& tris, std::size_t nv,
              MeshBuffers::Scratch& sc) {
  // Half-edges bucketed by their lower vertex (a counting sort: linear, uploads stay cheap),
  // each stored as (higher vertex << 1 | direction); within a bucket (a handful of entries)
  // sorted, the half-edges of one edge are neighbours, one of each direction when the two
  // triangles agree. Indices are < nv (checked by the caller).
  auto& start = sc.start;
  start.assign(nv + 1, 0);
  bool degenerate = false;
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      if (a == b)
        degenerate = true;
      else
        ++start[std::min(a, b) + 1];
    }
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  auto& half = sc.half;
  half.resize(start[nv]);
  auto& cursor = sc.cursor;
  cursor.assign(start.begin(), start.end() - 1);
  for (const auto& t : tris)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      if (a == b) continue;
      half[cursor[std::min(a, b)]++] =
          (static_cast<std::uint64_t>(std::max(a, b)) << 1) | (a < b ? 1u : 0u);
    }
  Topology& top = sc.top;
  top.edge_indices.clear();
  top.groups.clear();
  bool consistent = !degenerate;
  auto& by_count = sc.by_count;
  for (auto& e : by_count) e.clear();
  for (std::size_t lo = 0; lo < nv; ++lo) {
    const auto b0 = half.begin() + start[lo], b1 = half.begin() + start[lo + 1];
    std::sort(b0, b1);
    for (auto it = b0; it != b1;) {
      const std::uint64_t hi = *it >> 1;
      int n = 0, forward = 0;
      for (; it != b1 && (*it >> 1) == hi; ++it, ++n) forward += static_cast<int>(*it & 1u);
      if (n != 2 || forward != 1) consistent = false;
      if (by_count.size() <= static_cast<std::size_t>(n)) by_count.resize(n + 1);
      auto& e = by_count[n];
      e.push_back(static_cast<std::uint32_t>(lo));
      e.push_back(static_cast<std::uint32_t>(hi));
    }
  }
  for (std::size_t n = 0; n < by_count.size(); ++n) {
    const auto& e = by_count[n];
    if (e.empty()) continue;
    top.groups.push_back({static_cast<int>(n), static_cast<GLsizei>(top.edge_indices.size()),
                          static_cast<GLsizei>(e.size())});
    top.edge_indices.insert(top.edge_indices.end(), e.begin(), e.end());
  }
  top.closed_consistent = consistent && !tris.empty();
}

}  // namespace

void MeshBuffers::add(const Mesh& m, std::size_t phase, Scratch& sc) {
  const std::size_t nv = m.vertices.size();
  auto& normals = sc.normals;
  normals.assign(nv, Vec3{0, 0, 0});
  double volume6 = 0;  // 6 x the signed volume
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
    volume6 += dot(m.vertices[tri[0]], cross(m.vertices[tri[1]], m.vertices[tri[2]]));
  }
  topology(m.triangles, nv, sc);
  const Topology& top = sc.top;
  auto& data = sc.data;
  data.clear();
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
  glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(data.size() * sizeof(float)), data.data(),
               GL_STATIC_DRAW);
  auto attributes = [] {
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float),
                          reinterpret_cast<void*>(3 * sizeof(float)));
  };
  glBindVertexArray(g.vao);
  attributes();
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.ibo);
  static_assert(sizeof(m.triangles[0]) == 3 * sizeof(std::uint32_t), "triangles are packed");
  glBufferData(GL_ELEMENT_ARRAY_BUFFER,
               static_cast<GLsizeiptr>(m.triangles.size() * 3 * sizeof(std::uint32_t)),
               m.triangles.data(), GL_STATIC_DRAW);
  // The same vertices, indexed by the distinct edges.
  glGenVertexArrays(1, &g.edge_vao);
  glGenBuffers(1, &g.edge_ibo);
  glBindVertexArray(g.edge_vao);
  attributes();
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.edge_ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER,
               static_cast<GLsizeiptr>(top.edge_indices.size() * sizeof(std::uint32_t)),
               top.edge_indices.data(), GL_STATIC_DRAW);
  glBindVertexArray(0);
  g.count = static_cast<GLsizei>(m.triangles.size() * 3);
  g.edge_groups = top.groups;
  // A closed mesh of (numerically) zero volume has no meaningful outside.
  const Vec3 ext = hi_ - lo_;
  const double scale = std::max({ext.x, ext.y, ext.z, 1e-30});
  if (top.closed_consistent && std::abs(volume6) > 1e-9 * scale * scale * scale)
    g.orientation = volume6 > 0 ? 1 : -1;
  meshes_.push_back(g);
}

void MeshBuffers::upload(const MeshSeries& s) {
  clear();
  Scratch sc;
  for (std::size_t i = 0; i < s.phases.size(); ++i) {
    if (!s.phases[i])
      throw std::runtime_error("mesh series: phase " + std::to_string(i) + " has no mesh");
    add(*s.phases[i], i, sc);
  }
  ++uploads_;
  check_gl("mesh upload");
}

void MeshBuffers::upload(const Mesh& m) {
  clear();
  Scratch sc;
  add(m, 0, sc);
  ++uploads_;
  check_gl("mesh upload");
}

void MeshBuffers::draw(std::size_t phase) const {
  const Gpu& g = meshes_.at(phase);
  glBindVertexArray(g.vao);
  glDrawElements(GL_TRIANGLES, g.count, GL_UNSIGNED_INT, nullptr);
  glBindVertexArray(0);
}

void MeshBuffers::draw_edges(std::size_t phase, const EdgeGroup& e) const {
  const Gpu& g = meshes_.at(phase);
  glBindVertexArray(g.edge_vao);
  glDrawElements(
      GL_LINES, e.count, GL_UNSIGNED_INT,
      reinterpret_cast<void*>(static_cast<std::uintptr_t>(e.first) * sizeof(std::uint32_t)));
  glBindVertexArray(0);
}

std::size_t MeshBuffers::edges(std::size_t phase) const {
  std::size_t n = 0;
  for (const auto& e : meshes_.at(phase).edge_groups) n += static_cast<std::size_t>(e.count) / 2;
  return n;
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
                                std::vector<std::string>& warnings, bool* whole) const {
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
  if (whole) *whole = wmin > near_mm;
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
  const double lo = level - window / 2, hi = level + window / 2;
  const double scale = 65535.0 / std::max(hi - lo, 1e-6);
  glUniform1f(frame_prog_.uniform("scale"), static_cast<float>(scale));
  glUniform1f(frame_prog_.uniform("offset"), static_cast<float>(-lo / std::max(hi - lo, 1e-6)));
  glUniform1i(frame_prog_.uniform("invert"), s.invert ? 1 : 0);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  fullscreen_.draw();
}

namespace {

// Back-face culling that leaves the picture unchanged. For a closed, consistently oriented mesh
// wholly in front of the near plane, the front-most surface along any ray is a face whose
// outward normal points at the source, and those faces cover the silhouette exactly; the other
// half need not be rasterised. GL decides facing by the winding in window coordinates: with M
// the 3x3 block of the clip matrix's x, y and w rows, a triangle whose winding normal n points
// at the centre C has det[X1 - C, X2 - C, X3 - C] = (X1 - C).n < 0, so its window-space winding
// has the sign of -det M. Returns whether culling is on (the caller turns it off).
bool cull_far_side(const std::array<float, 16>& clip, int orientation, bool whole_in_front) {
  if (orientation == 0 || !whole_in_front) {
    glDisable(GL_CULL_FACE);
    return false;
  }
  auto m = [&](int r, int c) { return static_cast<double>(clip[c * 4 + r]); };  // column-major
  const int R[3] = {0, 1, 3};
  const double det = m(R[0], 0) * (m(R[1], 1) * m(R[2], 2) - m(R[1], 2) * m(R[2], 1)) -
                     m(R[0], 1) * (m(R[1], 0) * m(R[2], 2) - m(R[1], 2) * m(R[2], 0)) +
                     m(R[0], 2) * (m(R[1], 0) * m(R[2], 1) - m(R[1], 1) * m(R[2], 0));
  glFrontFace(det > 0 ? GL_CW : GL_CCW);  // "front": the winding normal points at the source
  glCullFace(orientation > 0 ? GL_BACK : GL_FRONT);
  glEnable(GL_CULL_FACE);
  return true;
}

void no_culling() {
  glDisable(GL_CULL_FACE);
  glFrontFace(GL_CCW);
  glCullFace(GL_BACK);
}

// The window-space rectangle (GL's bottom-left origin) that holds the projection of the box
// lo..hi, grown by `margin` pixels and clipped to the target; false when a corner is not in
// front of the source (then the projection is unbounded).
bool projected_box(const std::array<float, 16>& clip, const Vec3& lo, const Vec3& hi, int width,
                   int height, int margin, std::array<int, 4>& xywh) {
  double x0 = std::numeric_limits<double>::max(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int k = 0; k < 8; ++k) {
    const double X[4] = {k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z, 1.0};
    double c[4] = {0, 0, 0, 0};
    for (int r = 0; r < 4; ++r)
      for (int j = 0; j < 4; ++j) c[r] += static_cast<double>(clip[j * 4 + r]) * X[j];
    if (!(c[3] > 0)) return false;
    const double wx = (c[0] / c[3] + 1) * 0.5 * width, wy = (c[1] / c[3] + 1) * 0.5 * height;
    x0 = std::min(x0, wx);
    x1 = std::max(x1, wx);
    y0 = std::min(y0, wy);
    y1 = std::max(y1, wy);
  }
  const double big = 4.0 * (width + height);  // keep the casts in range
  const int ix0 = std::max(0, static_cast<int>(std::floor(std::max(x0, -big))) - margin);
  const int iy0 = std::max(0, static_cast<int>(std::floor(std::max(y0, -big))) - margin);
  const int ix1 = std::min(width, static_cast<int>(std::ceil(std::min(x1, big))) + margin);
  const int iy1 = std::min(height, static_cast<int>(std::ceil(std::min(y1, big))) + margin);
  xywh = {ix0, iy0, std::max(0, ix1 - ix0), std::max(0, iy1 - iy0)};
  return true;
}

}  // namespace

void OverlayRenderer::draw_mesh(const std::array<float, 16>& clip, const Vec3& eye, int phase,
                                const OverlayStyle& s, int width, int height, bool whole) {
  GLint prev_fbo = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &prev_fbo);
  const auto ph = static_cast<std::size_t>(phase);
  const int orientation = meshes_.closed_orientation(ph);
  const Rgba col{s.color[0], s.color[1], s.color[2], std::clamp(s.opacity, 0.0f, 1.0f)};
  no_culling();
  if (s.mode == OverlayMode::Surface || s.mode == OverlayMode::SurfaceOutline) {
    glClear(GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    cull_far_side(clip, orientation, whole);
    // Pass 1: depth only (no varyings, no shading), so pass 2 blends the front-most surface once
    // per pixel.
    mask_prog_.use();
    glUniformMatrix4fv(mask_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    meshes_.draw(ph);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    surface_prog_.use();
    glUniformMatrix4fv(surface_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glUniform3f(surface_prog_.uniform("eye"), static_cast<float>(eye.x), static_cast<float>(eye.y),
                static_cast<float>(eye.z));
    glUniform4fv(surface_prog_.uniform("color"), 1, col.data());
    glDepthFunc(GL_EQUAL);
    glDepthMask(GL_FALSE);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    meshes_.draw(ph);
    glDisable(GL_BLEND);
    glDepthMask(GL_TRUE);
    glDepthFunc(GL_LESS);
    glDisable(GL_DEPTH_TEST);
    no_culling();
  }
  if (s.mode == OverlayMode::Wireframe) {
    surface_prog_.use();
    glUniformMatrix4fv(surface_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glUniform3f(surface_prog_.uniform("eye"), static_cast<float>(eye.x), static_cast<float>(eye.y),
                static_cast<float>(eye.z));
    glDisable(GL_DEPTH_TEST);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    // Every distinct edge once, as a line. Drawn as the outlines of its triangles (polygon mode
    // GL_LINE), an edge shared by k triangles would be blended k times; blending the same colour
    // once with opacity 1 - (1 - a)^k gives that look at a fraction of the cost.
    for (const auto& g : meshes_.edge_groups(ph)) {
      Rgba c = col;
      c[3] = 1.0f - std::pow(1.0f - col[3], static_cast<float>(std::max(g.shared_by, 1)));
      glUniform4fv(surface_prog_.uniform("color"), 1, c.data());
      meshes_.draw_edges(ph, g);
    }
    glDisable(GL_BLEND);
  }
  if (s.mode == OverlayMode::Outline || s.mode == OverlayMode::SurfaceOutline) {
    const int radius = std::clamp(s.line_width, 1, 8);
    mask_fb_.ensure(width, height, false, GL_R8);
    mask_fb_.bind();
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT);
    mask_prog_.use();
    glUniformMatrix4fv(mask_prog_.uniform("clip"), 1, GL_FALSE, clip.data());
    glDisable(GL_DEPTH_TEST);
    cull_far_side(clip, orientation, whole);  // the near side covers the silhouette exactly
    meshes_.draw(ph);
    no_culling();
    glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(prev_fbo));
    glViewport(0, 0, width, height);
    // The edge test runs only where the silhouette can be: the projected bounds of the meshes.
    std::array<int, 4> box{};
    const bool boxed =
        projected_box(clip, meshes_.lo(), meshes_.hi(), width, height, radius + 2, box);
    if (boxed) {
      glEnable(GL_SCISSOR_TEST);
      glScissor(box[0], box[1], box[2], box[3]);
    }
    outline_prog_.use();
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, mask_fb_.color_texture());
    glUniform1i(outline_prog_.uniform("mask"), 0);
    glUniform1i(outline_prog_.uniform("radius"), radius);
    const Rgba oc{s.color[0], s.color[1], s.color[2],
                  s.mode == OverlayMode::Outline ? std::max(col[3], 0.9f) : 1.0f};
    glUniform4fv(outline_prog_.uniform("color"), 1, oc.data());
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    if (!boxed || (box[2] > 0 && box[3] > 0)) fullscreen_.draw();
    glDisable(GL_BLEND);
    glDisable(GL_SCISSOR_TEST);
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
  PassClock clock(profiling_);
  times_ = {};
  cpu_times_ = {};
  draw_frame(frame, style);
  clock.mark(times_.frame_ms, cpu_times_.frame_ms);
  if (projection && series_ && phase >= 0 && static_cast<std::size_t>(phase) < meshes_.size()) {
    Projection p = *projection;
    if (p.width <= 0 || p.height <= 0) {
      p.width = frame.width;
      p.height = frame.height;
    }
    std::array<float, 16> clip{};
    Vec3 eye;
    bool whole = false;
    if (mesh_clip(p, clip, eye, warnings, &whole))
      draw_mesh(clip, eye, phase, style, frame.width, frame.height, whole);
  }
  clock.mark(times_.mesh_ms, cpu_times_.mesh_ms);
  draw_annotations(frame.width, frame.height, ecg, text);
  clock.mark(times_.annotations_ms, cpu_times_.annotations_ms);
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
  PassClock clock(profiling_);
  Image2D img = read_rgb(frame.width, frame.height);
  clock.mark(times_.readback_ms, cpu_times_.readback_ms);
  return img;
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
