// nodes/segmentation/binary_ops.cpp — thresholds, 3-D morphology and 3-D connected components
// (see binary_ops.hpp). Morphology uses OpenCV's 2-D erode/dilate per slice with the exact
// cross-section of the ellipsoidal element at each slice offset, combined across offsets: that
// is an exact 3-D ellipsoid element with anisotropic spacing, and OpenCV does the heavy lifting.
#include "nodes/segmentation/binary_ops.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace cathflow::segmentation {

std::pair<float, float> intensity_range(const Volume& v) {
  if (v.voxels.empty()) throw std::invalid_argument("the volume has no voxels");
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  for (float x : v.voxels) {
    if (std::isnan(x)) continue;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  if (lo > hi) throw std::invalid_argument("the volume holds only NaN values");
  return {lo, hi};
}

double otsu_level(const Volume& v, int bins) {
  const auto [lo, hi] = intensity_range(v);
  if (!(hi > lo)) return lo;
  std::vector<double> hist(bins, 0.0);
  const double scale = bins / (double(hi) - lo);
  for (float x : v.voxels) {
    if (std::isnan(x)) continue;
    int b = static_cast<int>((x - lo) * scale);
    hist[std::clamp(b, 0, bins - 1)] += 1;
  }
  double total = 0, sum_all = 0;
  for (int b = 0; b < bins; ++b) {
    total += hist[b];
    sum_all += b * hist[b];
  }
  double w0 = 0, sum0 = 0, best = -1;
  int best_b = 0;
  for (int b = 0; b < bins - 1; ++b) {
    w0 += hist[b];
    sum0 += b * hist[b];
    const double w1 = total - w0;
    if (w0 == 0 || w1 == 0) continue;
    const double m0 = sum0 / w0, m1 = (sum_all - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_b = b;
    }
  }
  return lo + (best_b + 1) / scale;  // upper edge of the last background bin
}

LabelVolume threshold_above(const Volume& v, double level, std::uint8_t label) {
  LabelVolume out;
  out.geom = v.geom;
  out.cine = v.cine;
  out.source_level = level;
  out.labels.resize(v.voxels.size());
  for (std::size_t n = 0; n < v.voxels.size(); ++n)
    out.labels[n] = v.voxels[n] > level ? label : 0;  // NaN compares false: background
  return out;
}

std::size_t count_foreground(const LabelVolume& l) {
  return static_cast<std::size_t>(
      std::count_if(l.labels.begin(), l.labels.end(), [](std::uint8_t x) { return x != 0; }));
}

std::array<int, 3> element_radius_voxels(const VolumeGeometry& g, double radius_mm) {
  std::array<int, 3> r{};
  for (int a = 0; a < 3; ++a) r[a] = static_cast<int>(std::floor(radius_mm / g.spacing[a] + 1e-9));
  return r;
}

namespace {

void check_geometry(const LabelVolume& l) {
  if (l.labels.size() != l.geom.voxel_count())
    throw std::invalid_argument("label volume holds " + std::to_string(l.labels.size()) +
                                " voxels but its geometry says " +
                                std::to_string(l.geom.voxel_count()));
}

// Erosion (is_erode) or dilation with an exact ellipsoid element.
LabelVolume morph(const LabelVolume& in, double radius_mm, std::uint8_t label, bool is_erode) {
  check_geometry(in);
  if (!(radius_mm >= 0)) throw std::invalid_argument("radius must be >= 0 mm");
  const auto& g = in.geom;
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const auto rv = element_radius_voxels(g, radius_mm);
  const double sx = g.spacing[0], sy = g.spacing[1], sz = g.spacing[2];

  std::vector<cv::Mat> src(nz);
  for (int k = 0; k < nz; ++k) {
    src[k] = cv::Mat(ny, nx, CV_8U);
    const std::uint8_t* s = in.labels.data() + static_cast<std::size_t>(k) * nx * ny;
    for (int n = 0; n < nx * ny; ++n) src[k].data[n] = s[n] ? 255 : 0;
  }
  // One 2-D kernel per slice offset dz: the ellipsoid's cross-section there.
  std::vector<cv::Mat> kernels;
  for (int dz = -rv[2]; dz <= rv[2]; ++dz) {
    const double r2 = radius_mm * radius_mm - (dz * sz) * (dz * sz);
    cv::Mat kern = cv::Mat::zeros(2 * rv[1] + 1, 2 * rv[0] + 1, CV_8U);
    for (int dy = -rv[1]; dy <= rv[1]; ++dy)
      for (int dx = -rv[0]; dx <= rv[0]; ++dx)
        if ((dx * sx) * (dx * sx) + (dy * sy) * (dy * sy) <= r2 + 1e-9)
          kern.at<std::uint8_t>(dy + rv[1], dx + rv[0]) = 1;
    kernels.push_back(kern);
  }

  LabelVolume out;
  out.geom = g;
  out.cine = in.cine;
  out.source_level = in.source_level;
  out.labels.assign(in.labels.size(), 0);
  cv::Mat acc(ny, nx, CV_8U), tmp;
  for (int k = 0; k < nz; ++k) {
    acc.setTo(is_erode ? 255 : 0);
    for (int dz = -rv[2]; dz <= rv[2]; ++dz) {
      const int kk = k + dz;
      if (kk < 0 || kk >= nz) {
        if (is_erode) acc.setTo(0);  // outside is background: erosion there empties the voxel
        continue;
      }
      const cv::Mat& kern = kernels[dz + rv[2]];
      if (is_erode) {
        cv::erode(src[kk], tmp, kern, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
        cv::bitwise_and(acc, tmp, acc);
      } else {
        cv::dilate(src[kk], tmp, kern, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
        cv::bitwise_or(acc, tmp, acc);
      }
    }
    std::uint8_t* d = out.labels.data() + static_cast<std::size_t>(k) * nx * ny;
    for (int n = 0; n < nx * ny; ++n) d[n] = acc.data[n] ? label : 0;
  }
  return out;
}

}  // namespace

LabelVolume erode(const LabelVolume& in, double r, std::uint8_t label) {
  return morph(in, r, label, true);
}
LabelVolume dilate(const LabelVolume& in, double r, std::uint8_t label) {
  return morph(in, r, label, false);
}
LabelVolume open(const LabelVolume& in, double r, std::uint8_t label) {
  return dilate(erode(in, r, label), r, label);
}
LabelVolume close(const LabelVolume& in, double r, std::uint8_t label) {
  return erode(dilate(in, r, label), r, label);
}

namespace {
struct UnionFind {
  std::vector<std::int32_t> parent;
  std::int32_t find(std::int32_t a) {
    while (parent[a] != a) {
      parent[a] = parent[parent[a]];
      a = parent[a];
    }
    return a;
  }
  void unite(std::int32_t a, std::int32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent[a] = b;  // the smaller provisional id (earlier voxel) is the root
  }
};
}  // namespace

ComponentLabels connected_components(const LabelVolume& l, Connectivity c) {
  check_geometry(l);
  const int nx = l.geom.size[0], ny = l.geom.size[1], nz = l.geom.size[2];
  // Backward neighbours (already visited in storage order).
  std::vector<std::array<int, 3>> nb;
  for (int dz = -1; dz <= 0; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (dz == 0 && (dy > 0 || (dy == 0 && dx >= 0))) continue;
        const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (c == Connectivity::Six && manhattan != 1) continue;
        nb.push_back({dx, dy, dz});
      }

  ComponentLabels out;
  out.id.assign(l.labels.size(), 0);
  UnionFind uf;
  uf.parent.push_back(0);  // provisional id 0 unused
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t n = l.geom.index(i, j, k);
        if (!l.labels[n]) continue;
        std::int32_t cur = 0;
        for (const auto& d : nb) {
          const int ii = i + d[0], jj = j + d[1], kk = k + d[2];
          if (ii < 0 || jj < 0 || kk < 0 || ii >= nx || jj >= ny) continue;
          const std::int32_t o = out.id[l.geom.index(ii, jj, kk)];
          if (!o) continue;
          if (!cur)
            cur = o;
          else
            uf.unite(cur, o);
        }
        if (!cur) {
          cur = static_cast<std::int32_t>(uf.parent.size());
          uf.parent.push_back(cur);
        }
        out.id[n] = cur;
      }
  // Resolve roots, count sizes.
  std::vector<std::size_t> root_size(uf.parent.size(), 0);
  for (auto& v : out.id)
    if (v) {
      v = uf.find(v);
      ++root_size[v];
    }
  std::vector<std::int32_t> roots;
  for (std::size_t r = 1; r < uf.parent.size(); ++r)
    if (root_size[r]) roots.push_back(static_cast<std::int32_t>(r));
  // Roots are the smallest provisional id of their component, i.e. in first-voxel order.
  std::stable_sort(roots.begin(), roots.end(),
                   [&](std::int32_t a, std::int32_t b) { return root_size[a] > root_size[b]; });
  std::vector<std::int32_t> rank(uf.parent.size(), 0);
  for (std::size_t n = 0; n < roots.size(); ++n) {
    rank[roots[n]] = static_cast<std::int32_t>(n + 1);
    out.sizes.push_back(root_size[roots[n]]);
  }
  for (auto& v : out.id)
    if (v) v = rank[v];
  return out;
}

LabelVolume keep_component(const LabelVolume& l, const ComponentLabels& cc, std::int32_t which,
                           std::uint8_t label) {
  LabelVolume out;
  out.geom = l.geom;
  out.cine = l.cine;
  out.source_level = l.source_level;
  out.labels.resize(l.labels.size());
  for (std::size_t n = 0; n < l.labels.size(); ++n) out.labels[n] = cc.id[n] == which ? label : 0;
  return out;
}

bool patient_to_voxel(const VolumeGeometry& g, const Vec3& p, std::array<int, 3>& ijk) {
  const Vec3 x = inverse(g.index_to_patient).transform_point(p);
  for (int a = 0; a < 3; ++a) {
    const double r = std::round(x[a]);
    if (r < 0 || r >= g.size[a]) return false;
    ijk[a] = static_cast<int>(r);
  }
  return true;
}

double voxel_volume_ml(const VolumeGeometry& g) {
  return g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0;
}

std::string volume_bounds_text(const VolumeGeometry& g) {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  const double e[3] = {double(std::max(0, g.size[0] - 1)), double(std::max(0, g.size[1] - 1)),
                       double(std::max(0, g.size[2] - 1))};
  for (int c = 0; c < 8; ++c) {
    const Vec3 p = g.to_patient({c & 1 ? e[0] : 0.0, c & 2 ? e[1] : 0.0, c & 4 ? e[2] : 0.0});
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  const Vec3 m = g.to_patient({e[0] / 2, e[1] / 2, e[2] / 2});
  char b[320];
  std::snprintf(b, sizeof b,
                "the volume spans x %.1f..%.1f, y %.1f..%.1f, z %.1f..%.1f mm (patient LPS, voxel "
                "centres; centre (%.1f, %.1f, %.1f) mm; %d x %d x %d voxels)",
                lo.x, hi.x, lo.y, hi.y, lo.z, hi.z, m.x, m.y, m.z, g.size[0], g.size[1], g.size[2]);
  return b;
}

}  // namespace cathflow::segmentation
