// nodes/meshing/marching_cubes.cpp — marching cubes with a generated, topologically consistent
// case table (see marching_cubes.hpp for the construction and why it is crack-free), vertex
// welding on shared cube edges through two rolling slabs of edge->vertex ids, and the
// (optionally smoothed) label indicator field.
#include "nodes/meshing/marching_cubes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace cathflow::meshing {
namespace {

struct CubeEdge {
  int axis;
  int c0, c1;  // corner ids
};

std::array<CubeEdge, 12> make_edges() {
  std::array<CubeEdge, 12> e{};
  for (int a = 0; a < 3; ++a) {
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int b = 0; b < 4; ++b) {
      const int c0 = ((b & 1) << u) | (((b >> 1) & 1) << v);
      e[a * 4 + b] = {a, c0, c0 | (1 << a)};
    }
  }
  return e;
}
const std::array<CubeEdge, 12> kEdges = make_edges();

int edge_between(int c0, int c1) {
  for (int n = 0; n < 12; ++n)
    if ((kEdges[n].c0 == c0 && kEdges[n].c1 == c1) || (kEdges[n].c0 == c1 && kEdges[n].c1 == c0))
      return n;
  throw std::logic_error("marching cubes: corners are not adjacent");
}

// Whether two cube edges bound a common face (their four corners lie in one face).
bool share_face(int e1, int e2) {
  const int m1 = (1 << kEdges[e1].c0) | (1 << kEdges[e1].c1);
  const int m2 = (1 << kEdges[e2].c0) | (1 << kEdges[e2].c1);
  const int m = m1 | m2;
  for (int a = 0; a < 3; ++a)
    for (int side = 0; side < 2; ++side) {
      int face = 0;
      for (int c = 0; c < 8; ++c)
        if (((c >> a) & 1) == side) face |= 1 << c;
      if ((m & ~face) == 0) return true;
    }
  return false;
}

Vec3 corner_pos(int c) {
  return {double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)};
}
Vec3 edge_mid(int e) {
  return (corner_pos(kEdges[e].c0) + corner_pos(kEdges[e].c1)) * 0.5;
}

using Table = std::array<std::vector<std::array<std::uint8_t, 3>>, 256>;

Table build_table() {
  Table table;
  for (int config = 0; config < 256; ++config) {
    auto inside = [&](int c) { return (config >> c) & 1; };
    std::array<int, 12> next;
    next.fill(-1);
    auto add_segment = [&](int ep, int eq, const Vec3& normal, const Vec3& inside_ref) {
      const Vec3 p = edge_mid(ep), q = edge_mid(eq);
      // Inside on the right seen from outside the face: cross(n, q - p) points away from it.
      if (dot(cross(normal, q - p), inside_ref - (p + q) * 0.5) > 0) std::swap(ep, eq);
      if (next[ep] != -1) throw std::logic_error("marching cubes: edge point used twice");
      next[ep] = eq;
    };
    for (int a = 0; a < 3; ++a)
      for (int side = 0; side < 2; ++side) {
        const int u = (a + 1) % 3, v = (a + 2) % 3;
        const int base = side << a;
        const std::array<int, 4> cyc = {base, base | (1 << u), base | (1 << u) | (1 << v),
                                        base | (1 << v)};
        Vec3 normal{};
        normal[a] = side ? 1.0 : -1.0;
        int n_in = 0;
        Vec3 centroid{};
        for (int c : cyc)
          if (inside(c)) {
            ++n_in;
            centroid += corner_pos(c);
          }
        if (n_in == 0 || n_in == 4) continue;
        centroid = centroid / n_in;
        std::array<int, 4> ce;  // face edge n joins cyc[n] and cyc[n+1]
        for (int n = 0; n < 4; ++n) ce[n] = edge_between(cyc[n], cyc[(n + 1) % 4]);
        const bool diagonal = n_in == 2 && inside(cyc[0]) == inside(cyc[2]);
        if (diagonal) {
          // Ambiguous face: cut each inside corner off on its own (inside is 6-connected).
          for (int n = 0; n < 4; ++n)
            if (inside(cyc[n])) add_segment(ce[(n + 3) % 4], ce[n], normal, corner_pos(cyc[n]));
        } else {
          std::vector<int> crossing;
          for (int n = 0; n < 4; ++n)
            if (inside(cyc[n]) != inside(cyc[(n + 1) % 4])) crossing.push_back(ce[n]);
          add_segment(crossing[0], crossing[1], normal, centroid);
        }
      }
    std::array<bool, 12> used{};
    for (int start = 0; start < 12; ++start) {
      if (next[start] == -1 || used[start]) continue;
      std::vector<int> loop;
      for (int e = start; !used[e]; e = next[e]) {
        used[e] = true;
        loop.push_back(e);
        if (next[e] == -1) throw std::logic_error("marching cubes: open iso-line loop");
      }
      // Fan from a vertex none of whose diagonals joins two points of one cube face: such a
      // diagonal can only cross an ambiguous face, and the neighbouring cube could pick the
      // same one, making that edge shared by four triangles.
      const std::size_t n = loop.size();
      std::size_t apex = n;
      for (std::size_t s = 0; s < n && apex == n; ++s) {
        bool ok = true;
        for (std::size_t j = 2; j + 1 < n && ok; ++j) ok = !share_face(loop[s], loop[(s + j) % n]);
        if (ok) apex = s;
      }
      if (apex == n) throw std::logic_error("marching cubes: no manifold fan for a loop");
      for (std::size_t q = 1; q + 1 < n; ++q)
        table[config].push_back({std::uint8_t(loop[apex]), std::uint8_t(loop[(apex + q) % n]),
                                 std::uint8_t(loop[(apex + q + 1) % n])});
    }
  }
  return table;
}

const Table& table() {
  static const Table t = build_table();
  return t;
}

}  // namespace

const std::vector<std::array<std::uint8_t, 3>>& mc_case_triangles(int config) {
  return table().at(static_cast<std::size_t>(config));
}
std::array<int, 2> mc_edge_corners(int edge) {
  return {kEdges.at(edge).c0, kEdges.at(edge).c1};
}

double linear_determinant(const Mat4& m) {
  return m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) -
         m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) +
         m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
}

Mesh marching_cubes(const float* field, const VolumeGeometry& geom, float iso) {
  const int nx = geom.size[0], ny = geom.size[1], nz = geom.size[2];
  if (nx <= 0 || ny <= 0 || nz <= 0) throw std::invalid_argument("marching cubes: empty grid");
  const Table& tab = table();
  const int PX = nx + 2, PY = ny + 2;
  const std::size_t plane = static_cast<std::size_t>(PX) * PY;
  constexpr float kPad = -std::numeric_limits<float>::infinity();
  auto sample = [&](int px, int py, int pz) -> float {
    const int i = px - 1, j = py - 1, k = pz - 1;
    if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) return kPad;
    return field[geom.index(i, j, k)];
  };
  // Two padded sample planes (z = pz and pz + 1), refreshed per layer.
  std::vector<float> lo(plane), hi(plane);
  auto fill_plane = [&](std::vector<float>& dst, int pz) {
    for (int py = 0; py < PY; ++py)
      for (int px = 0; px < PX; ++px) dst[py * PX + px] = sample(px, py, pz);
  };
  // Edge -> vertex ids: x/y edges on the bottom and top planes, z edges between them.
  std::array<std::array<std::vector<std::int32_t>, 2>, 2> xy;
  for (auto& layer : xy)
    for (auto& v : layer) v.assign(plane, -1);
  std::vector<std::int32_t> zed(plane, -1);

  Mesh mesh;
  std::vector<Vec3>& verts = mesh.vertices;
  int bottom = 0;
  fill_plane(lo, 0);
  for (int pz = 0; pz + 1 < nz + 2; ++pz) {
    fill_plane(hi, pz + 1);
    const int top = 1 - bottom;
    for (auto& v : xy[top]) std::fill(v.begin(), v.end(), -1);
    std::fill(zed.begin(), zed.end(), -1);
    const float* planes[2] = {lo.data(), hi.data()};
    for (int py = 0; py + 1 < PY; ++py)
      for (int px = 0; px + 1 < PX; ++px) {
        int config = 0;
        float val[8];
        for (int c = 0; c < 8; ++c) {
          const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
          val[c] = planes[dz][(py + dy) * PX + px + dx];
          if (val[c] > iso) config |= 1 << c;
        }
        if (config == 0 || config == 255) continue;
        std::int32_t vid[12];
        std::uint16_t needed = 0;
        for (const auto& t : tab[config])
          for (auto e : t) needed |= std::uint16_t(1u << e);
        for (int e = 0; e < 12; ++e) {
          if (!(needed >> e & 1)) continue;
          const CubeEdge& ce = kEdges[e];
          const int sx = px + (ce.c0 & 1), sy = py + ((ce.c0 >> 1) & 1), sz = (ce.c0 >> 2) & 1;
          std::int32_t& slot =
              ce.axis == 2 ? zed[sy * PX + sx] : xy[sz ? top : bottom][ce.axis][sy * PX + sx];
          if (slot < 0) {
            const float v0 = val[ce.c0], v1 = val[ce.c1];
            double t = 0.5;
            if (v0 != kPad && v1 != kPad && v1 != v0) t = (double(iso) - v0) / (double(v1) - v0);
            t = std::clamp(t, 0.0, 1.0);
            Vec3 p{double(sx - 1), double(sy - 1), double(pz + sz - 1)};
            p[ce.axis] += t;
            slot = static_cast<std::int32_t>(verts.size());
            verts.push_back(p);
          }
          vid[e] = slot;
        }
        for (const auto& t : tab[config])
          mesh.triangles.push_back(
              {std::uint32_t(vid[t[0]]), std::uint32_t(vid[t[1]]), std::uint32_t(vid[t[2]])});
      }
    std::swap(lo, hi);
    bottom = top;
  }
  for (auto& p : verts) p = geom.index_to_patient.transform_point(p);
  if (linear_determinant(geom.index_to_patient) < 0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  return mesh;
}

namespace {
void gaussian_smooth(std::vector<float>& values, const VolumeGeometry& g, double sigma_mm,
                     int border) {
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  auto kernel = [&](double spacing) {
    const double s = sigma_mm / spacing;
    const int r = std::max(1, static_cast<int>(std::ceil(3 * s)));
    return cv::getGaussianKernel(2 * r + 1, s, CV_32F);
  };
  // In-plane: each slice is an ny x nx image. Through-plane: the volume viewed as an
  // nz x (nx*ny) image, filtered along its columns.
  const cv::Mat kx = kernel(g.spacing[0]), ky = kernel(g.spacing[1]), kz = kernel(g.spacing[2]);
  for (int k = 0; k < nz; ++k) {
    cv::Mat slice(ny, nx, CV_32F, values.data() + static_cast<std::size_t>(k) * nx * ny);
    cv::sepFilter2D(slice, slice, CV_32F, kx, ky, cv::Point(-1, -1), 0, border);
  }
  if (nz > 1) {
    cv::Mat stack(nz, nx * ny, CV_32F, values.data());
    const cv::Mat one = (cv::Mat_<float>(1, 1) << 1.f);
    cv::sepFilter2D(stack, stack, CV_32F, one, kz, cv::Point(-1, -1), 0, border);
  }
}
}  // namespace

std::vector<float> label_indicator(const LabelVolume& l, int label, double sigma_mm) {
  const auto& g = l.geom;
  if (l.labels.size() != g.voxel_count())
    throw std::invalid_argument("label volume holds " + std::to_string(l.labels.size()) +
                                " voxels but its geometry says " + std::to_string(g.voxel_count()));
  std::vector<float> f(l.labels.size());
  for (std::size_t n = 0; n < f.size(); ++n)
    f[n] = (label == 0 ? l.labels[n] != 0 : l.labels[n] == label) ? 1.f : 0.f;
  if (sigma_mm > 0) gaussian_smooth(f, g, sigma_mm, cv::BORDER_CONSTANT);
  return f;
}

SurfaceField make_surface_field(const LabelVolume& l, const FieldOptions& o, const Volume* image,
                                double level) {
  SurfaceField out;
  std::vector<float> ind = label_indicator(l, o.label, 0);
  std::size_t inside = 0;
  for (float v : ind) inside += v > 0.5f;
  if (inside == 0)
    throw std::invalid_argument(
        o.label == 0 ? std::string("the label volume has no foreground voxel")
                     : "the label volume has no voxel of label " + std::to_string(o.label));
  const VolumeGeometry& g = l.geom;
  out.geom = g;
  if (image) {
    if (image->geom.size != g.size || image->voxels.size() != g.voxel_count() ||
        max_abs_diff(image->geom.index_to_patient, g.index_to_patient) > 1e-3)
      throw std::invalid_argument(
          "the image does not have the label volume's geometry (size " +
          std::to_string(image->geom.size[0]) + "x" + std::to_string(image->geom.size[1]) + "x" +
          std::to_string(image->geom.size[2]) + " vs " + std::to_string(g.size[0]) + "x" +
          std::to_string(g.size[1]) + "x" + std::to_string(g.size[2]) + ")");
    if (!std::isfinite(level))
      throw std::invalid_argument("image mode needs the threshold level the labels were cut at");
    out.values = image->voxels;
    for (float& v : out.values)
      if (std::isnan(v)) v = static_cast<float>(level) - 1;
    if (o.sigma_mm > 0) gaussian_smooth(out.values, g, o.sigma_mm, cv::BORDER_REPLICATE);
    // Clamp so the mask decides inside/outside; keep a margin that float rounding in the
    // interpolation cannot cross.
    const float iso = static_cast<float>(level);
    const float margin = std::max(1e-3f, std::abs(iso) * 1e-4f);
    for (std::size_t n = 0; n < out.values.size(); ++n)
      out.values[n] = ind[n] > 0.5f ? std::max(out.values[n], iso + margin)
                                    : std::min(out.values[n], iso - margin);
    out.iso = iso;
    return out;
  }
  int factor = 1;
  if (o.max_slice_spacing_mm > 0 && g.spacing[2] > o.max_slice_spacing_mm && g.size[2] > 1)
    factor = static_cast<int>(std::ceil(g.spacing[2] / o.max_slice_spacing_mm - 1e-9));
  if (factor > 1) {
    const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
    const int nz2 = (nz - 1) * factor + 1;
    const std::size_t plane = static_cast<std::size_t>(nx) * ny;
    out.values.resize(plane * nz2);
    for (int k2 = 0; k2 < nz2; ++k2) {
      const int k = std::min(k2 / factor, nz - 2);
      const float t = float(k2 - k * factor) / factor;
      const float* a = ind.data() + plane * k;
      const float* b = a + plane;
      float* d = out.values.data() + plane * k2;
      for (std::size_t n = 0; n < plane; ++n) d[n] = a[n] + (b[n] - a[n]) * t;
    }
    out.geom.size[2] = nz2;
    out.geom.spacing[2] = g.spacing[2] / factor;
    for (int r = 0; r < 3; ++r) out.geom.index_to_patient(r, 2) = g.index_to_patient(r, 2) / factor;
  } else {
    out.values = std::move(ind);
  }
  if (!(o.sigma_mm > 0)) return out;
  gaussian_smooth(out.values, out.geom, o.sigma_mm, cv::BORDER_CONSTANT);
  if (o.preserve_volume) {
    // Fine-grid voxels the label stands for: each label voxel spans `factor` fine slices.
    const double target = double(inside) * factor;
    constexpr int kBins = 4096;
    std::vector<std::size_t> hist(kBins + 1, 0);
    for (float v : out.values)
      if (v > 0) hist[std::min(kBins, static_cast<int>(v * kBins))]++;
    double above = 0;
    int b = kBins;
    for (; b > 0; --b) {
      if (above + hist[b] >= target) break;
      above += hist[b];
    }
    const double frac = hist[b] ? (target - above) / hist[b] : 0.0;
    const double lvl = (b + 1 - std::clamp(frac, 0.0, 1.0)) / kBins;
    out.iso = static_cast<float>(std::clamp(lvl, 0.05, 0.95));
  }
  return out;
}

}  // namespace cathflow::meshing
