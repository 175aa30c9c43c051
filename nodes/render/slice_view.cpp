// nodes/render/slice_view.cpp — volume slice with label outlines and contours (slice_view.hpp).
#include "nodes/render/slice_view.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace cathflow::render {
namespace {

const char* const kImageFs = R"(#version 330 core
in vec2 uv;
uniform sampler2D img;
uniform float lo, hi;
out vec4 frag;
void main() {
  float v = texture(img, vec2(uv.x, 1.0 - uv.y)).r;
  float g = clamp((v - lo) / max(hi - lo, 1e-12), 0.0, 1.0);
  frag = vec4(g, g, g, 1.0);
})";

// Label outlines: a pixel whose label differs from a neighbour's (within `radius` output
// pixels) takes the colour of its label; label colours from a fixed palette.
const char* const kLabelFs = R"(#version 330 core
in vec2 uv;
uniform usampler2D lab;
uniform vec2 out_size;
uniform int radius;
out vec4 frag;
uint at(vec2 p) {
  ivec2 sz = textureSize(lab, 0);
  vec2 t = vec2(p.x, 1.0 - p.y) * vec2(sz);
  ivec2 q = clamp(ivec2(floor(t)), ivec2(0), sz - 1);
  return texelFetch(lab, q, 0).r;
}
vec3 palette(uint l) {
  vec3 c[6] = vec3[6](vec3(1.0, 0.25, 0.2), vec3(0.2, 1.0, 0.3), vec3(0.3, 0.5, 1.0),
                      vec3(1.0, 0.9, 0.2), vec3(1.0, 0.3, 1.0), vec3(0.3, 1.0, 1.0));
  return c[int((l - 1u) % 6u)];
}
void main() {
  uint c = at(uv);
  if (c == 0u) discard;
  vec2 d = 1.0 / out_size;
  bool edge = false;
  for (int k = 1; k <= radius; ++k) {
    edge = edge || at(uv + vec2(k, 0) * d) != c || at(uv - vec2(k, 0) * d) != c ||
           at(uv + vec2(0, k) * d) != c || at(uv - vec2(0, k) * d) != c;
  }
  if (!edge) discard;
  frag = vec4(palette(c), 1.0);
})";

// Index (i, j, k) of slice sample (a, b) for an axis.
std::array<int, 3> index_of(char axis, int slice, int a, int b, const std::array<int, 3>& n) {
  switch (axis) {
    case 'i':
      return {slice, a, n[2] - 1 - b};
    case 'j':
      return {a, slice, n[2] - 1 - b};
    default:
      return {a, b, slice};
  }
}

int axis_index(char a) {
  return a == 'i' ? 0 : a == 'j' ? 1 : 2;
}

}  // namespace

SliceGeometry slice_geometry(const VolumeGeometry& g, const SliceViewStyle& s) {
  SliceGeometry r;
  const int ax = axis_index(s.axis);
  const int ua = ax == 0 ? 1 : 0, va = ax == 2 ? 1 : 2;
  r.nu = g.size[ua];
  r.nv = g.size[va];
  r.su = g.spacing[ua];
  r.sv = g.spacing[va];
  if (r.nu <= 0 || r.nv <= 0)
    throw std::invalid_argument("slice view: the volume is empty (" + std::to_string(g.size[0]) +
                                "x" + std::to_string(g.size[1]) + "x" + std::to_string(g.size[2]) +
                                ")");
  const double px = s.pixel_mm > 0 ? s.pixel_mm : std::min(r.su, r.sv);
  r.out_w = std::max(1, static_cast<int>(std::lround(r.nu * r.su / px)));
  r.out_h = std::max(1, static_cast<int>(std::lround(r.nv * r.sv / px)));
  if (r.out_w > 8192 || r.out_h > 8192)
    throw std::invalid_argument("slice view: output " + std::to_string(r.out_w) + "x" +
                                std::to_string(r.out_h) +
                                " px is too large (at most 8192); raise pixel_mm");
  return r;
}

SliceViewRenderer::SliceViewRenderer()
    : image_prog_(kFullscreenVertexShader, kImageFs, "slice image"),
      label_prog_(kFullscreenVertexShader, kLabelFs, "slice labels") {}

SliceViewRenderer::~SliceViewRenderer() {
  if (image_tex_) glDeleteTextures(1, &image_tex_);
  if (label_tex_) glDeleteTextures(1, &label_tex_);
}

void SliceViewRenderer::draw(const Volume* vol, const LabelVolume* lab, const ContourStack* cs,
                             const SliceViewStyle& st) {
  const VolumeGeometry* g = vol ? &vol->geom : lab ? &lab->geom : nullptr;
  if (!g) throw std::invalid_argument("slice view: neither a volume nor labels to show");
  if (vol && lab && vol->geom.size != lab->geom.size)
    throw std::invalid_argument(
        "slice view: labels " + std::to_string(lab->geom.size[0]) + "x" +
        std::to_string(lab->geom.size[1]) + "x" + std::to_string(lab->geom.size[2]) +
        " do not match the volume " + std::to_string(vol->geom.size[0]) + "x" +
        std::to_string(vol->geom.size[1]) + "x" + std::to_string(vol->geom.size[2]));
  const SliceGeometry sg = slice_geometry(*g, st);
  const int ax = axis_index(st.axis);
  const int slice = st.slice < 0 ? g->size[ax] / 2 : st.slice;
  if (slice >= g->size[ax])
    throw std::invalid_argument("slice view: slice " + std::to_string(slice) + " along " +
                                std::string(1, st.axis) + ": expected below " +
                                std::to_string(g->size[ax]));
  glDisable(GL_DEPTH_TEST);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glActiveTexture(GL_TEXTURE0);
  if (vol) {
    std::vector<float> px(static_cast<std::size_t>(sg.nu) * sg.nv);
    float lo = std::numeric_limits<float>::max(), hi = -lo;
    for (int b = 0; b < sg.nv; ++b)
      for (int a = 0; a < sg.nu; ++a) {
        const auto ijk = index_of(st.axis, slice, a, b, g->size);
        const float v = vol->at(ijk[0], ijk[1], ijk[2]);
        px[static_cast<std::size_t>(b) * sg.nu + a] = v;
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    if (!image_tex_) glGenTextures(1, &image_tex_);
    glBindTexture(GL_TEXTURE_2D, image_tex_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R32F, sg.nu, sg.nv, 0, GL_RED, GL_FLOAT, px.data());
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    double wlo = lo, whi = hi;
    if (st.window > 0) {
      wlo = st.level - st.window / 2;
      whi = st.level + st.window / 2;
    }
    image_prog_.use();
    glUniform1i(image_prog_.uniform("img"), 0);
    glUniform1f(image_prog_.uniform("lo"), static_cast<float>(wlo));
    glUniform1f(image_prog_.uniform("hi"), static_cast<float>(whi));
    fullscreen_.draw();
  }
  if (lab) {
    std::vector<std::uint8_t> px(static_cast<std::size_t>(sg.nu) * sg.nv);
    for (int b = 0; b < sg.nv; ++b)
      for (int a = 0; a < sg.nu; ++a) {
        const auto ijk = index_of(st.axis, slice, a, b, g->size);
        px[static_cast<std::size_t>(b) * sg.nu + a] = lab->at(ijk[0], ijk[1], ijk[2]);
      }
    if (!label_tex_) glGenTextures(1, &label_tex_);
    glBindTexture(GL_TEXTURE_2D, label_tex_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R8UI, sg.nu, sg.nv, 0, GL_RED_INTEGER, GL_UNSIGNED_BYTE,
                 px.data());
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    label_prog_.use();
    glUniform1i(label_prog_.uniform("lab"), 0);
    glUniform2f(label_prog_.uniform("out_size"), static_cast<float>(sg.out_w),
                static_cast<float>(sg.out_h));
    glUniform1i(label_prog_.uniform("radius"), std::clamp(st.outline_px, 1, 8));
    fullscreen_.draw();
  }
  const float s = std::max(1.0f, std::round(static_cast<float>(sg.out_h) / 256.0f));
  if (cs) {
    // Patient mm -> continuous index -> output pixels; contours of the shown slice only.
    Mat4 inv;
    if (!invert(g->index_to_patient, inv))
      throw std::invalid_argument("slice view: the volume's index_to_patient matrix is singular");
    const double ku = static_cast<double>(sg.out_w) / sg.nu,
                 kv = static_cast<double>(sg.out_h) / sg.nv;
    for (const auto& sl : cs->slices)
      for (const auto& c : sl.contours) {
        std::vector<std::array<float, 2>> pts;
        bool on_slice = !c.samples.empty();
        for (const auto& p : c.samples) {
          const Vec3 q = inv.transform_point(p);
          const double ijk[3] = {q.x, q.y, q.z};
          if (std::abs(ijk[ax] - slice) > 0.5) {
            on_slice = false;
            break;
          }
          double a = 0, b = 0;
          if (st.axis == 'k') {
            a = q.x;
            b = q.y;
          } else if (st.axis == 'j') {
            a = q.x;
            b = g->size[2] - 1 - q.z;
          } else {
            a = q.y;
            b = g->size[2] - 1 - q.z;
          }
          pts.push_back({static_cast<float>((a + 0.5) * ku), static_cast<float>((b + 0.5) * kv)});
        }
        if (!on_slice || pts.size() < 2) continue;
        pts.push_back(pts.front());
        canvas_.polyline(pts, std::max(1.0f, s * 0.75f),
                         c.flagged ? Rgba{1.0f, 0.6f, 0.0f, 1.0f} : st.contour_color);
      }
  }
  if (st.caption) {
    char b[64];
    std::snprintf(b, sizeof b, "%c = %d / %d", st.axis, slice, g->size[ax]);
    std::string cap = b;
    const CineInfo* ci = vol ? &vol->cine : &lab->cine;
    if (ci->phase_count > 1)
      cap += "  PHASE " + std::to_string(ci->phase_index) + "/" + std::to_string(ci->phase_count);
    canvas_.text(3 * s, 3 * s, cap, s, {1, 1, 0.4f, 1});
  }
  canvas_.flush(sg.out_w, sg.out_h);
  check_gl("slice view");
}

Image2D SliceViewRenderer::render(const Volume* vol, const LabelVolume* lab, const ContourStack* cs,
                                  const SliceViewStyle& st) {
  const VolumeGeometry* g = vol ? &vol->geom : lab ? &lab->geom : nullptr;
  if (!g) throw std::invalid_argument("slice view: neither a volume nor labels to show");
  const SliceGeometry sg = slice_geometry(*g, st);
  target_.ensure(sg.out_w, sg.out_h, false, GL_RGBA8);
  target_.bind();
  draw(vol, lab, cs, st);
  return read_rgb(sg.out_w, sg.out_h);
}

}  // namespace cathflow::render
