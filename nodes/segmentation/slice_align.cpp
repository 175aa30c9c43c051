// nodes/segmentation/slice_align.cpp — per-slice in-plane shift estimation and correction (see
// the header).
#include "nodes/segmentation/slice_align.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cathflow::segmentation {

namespace {

using Image = std::vector<double>;  // one slice, x fastest

void gaussian_smooth(Image& a, int nx, int ny, double sigma) {
  if (sigma <= 0) return;
  const int r = std::max(1, static_cast<int>(std::ceil(3 * sigma)));
  std::vector<double> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& v : k) v /= sum;
  Image t(a.size());
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      double s = 0;
      for (int d = -r; d <= r; ++d)
        s += k[d + r] * a[static_cast<std::size_t>(j) * nx + std::clamp(i + d, 0, nx - 1)];
      t[static_cast<std::size_t>(j) * nx + i] = s;
    }
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      double s = 0;
      for (int d = -r; d <= r; ++d)
        s += k[d + r] * t[static_cast<std::size_t>(std::clamp(j + d, 0, ny - 1)) * nx + i];
      a[static_cast<std::size_t>(j) * nx + i] = s;
    }
}

struct Region {
  int i0, i1, j0, j1;  // inclusive
};

// NCC of a(x, y, t) with b(x + dx, y + dy, t) over the region (pixels whose partner is inside
// b), all images of the stacks together.
double ncc(const std::vector<Image>& as, const std::vector<Image>& bs, int nx, int ny,
           const Region& r, int dx, int dy) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  long n = 0;
  for (std::size_t t = 0; t < as.size(); ++t) {
    const Image& a = as[t];
    const Image& b = bs[t];
    for (int j = r.j0; j <= r.j1; ++j) {
      const int jb = j + dy;
      if (jb < 0 || jb >= ny) continue;
      for (int i = r.i0; i <= r.i1; ++i) {
        const int ib = i + dx;
        if (ib < 0 || ib >= nx) continue;
        const double x = a[static_cast<std::size_t>(j) * nx + i];
        const double y = b[static_cast<std::size_t>(jb) * nx + ib];
        sa += x;
        sb += y;
        saa += x * x;
        sbb += y * y;
        sab += x * y;
        ++n;
      }
    }
  }
  if (n < 16) return -1;
  const double va = saa - sa * sa / n, vb = sbb - sb * sb / n;
  if (!(va > 0) || !(vb > 0)) return -1;
  return (sab - sa * sb / n) / std::sqrt(va * vb);
}

// Grey-scale closing (dilation then erosion) with a disc of radius r px: fills dark structures
// narrower than the disc (papillary muscles, trabeculae) inside the bright blood pool.
void grey_close(Image& a, int nx, int ny, int r) {
  if (r <= 0) return;
  std::vector<std::pair<int, int>> disc;
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      if (dx * dx + dy * dy <= r * r) disc.push_back({dx, dy});
  for (const bool dilate : {true, false}) {
    Image t(a.size());
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        double v = dilate ? -1e300 : 1e300;
        for (const auto& [dx, dy] : disc) {
          const double x = a[static_cast<std::size_t>(std::clamp(j + dy, 0, ny - 1)) * nx +
                             std::clamp(i + dx, 0, nx - 1)];
          v = dilate ? std::max(v, x) : std::min(v, x);
        }
        t[static_cast<std::size_t>(j) * nx + i] = v;
      }
    a.swap(t);
  }
}

// F(x + sx, y + sy), bilinear, edge values beyond the image.
Image resample(const Image& f, int nx, int ny, double sx, double sy) {
  Image out(f.size());
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = std::clamp(i + sx, 0.0, nx - 1.0), y = std::clamp(j + sy, 0.0, ny - 1.0);
      const int x0 = std::min(static_cast<int>(x), std::max(0, nx - 2));
      const int y0 = std::min(static_cast<int>(y), std::max(0, ny - 2));
      const int x1 = std::min(x0 + 1, nx - 1), y1 = std::min(y0 + 1, ny - 1);
      const double fx = x - x0, fy = y - y0;
      auto at = [&](int a, int b) { return f[static_cast<std::size_t>(b) * nx + a]; };
      out[static_cast<std::size_t>(j) * nx + i] =
          (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x1, y0)) +
          fy * ((1 - fx) * at(x0, y1) + fx * at(x1, y1));
    }
  return out;
}

// Removes the least-squares line (over the slice index) from s: the gauge of the neighbour method.
void remove_trend(std::vector<std::array<double, 2>>& s) {
  const int n = static_cast<int>(s.size());
  if (n < 2) return;
  const double km = 0.5 * (n - 1);
  double skk = 0;
  for (int k = 0; k < n; ++k) skk += (k - km) * (k - km);
  for (int c = 0; c < 2; ++c) {
    double m = 0, sk = 0;
    for (int k = 0; k < n; ++k) m += s[k][c] / n;
    for (int k = 0; k < n; ++k) sk += (k - km) * (s[k][c] - m);
    const double b = sk / skk;
    for (int k = 0; k < n; ++k) s[k][c] -= m + b * (k - km);
  }
}

double parabola_offset(double cm, double c0, double cp) {
  const double den = cm - 2 * c0 + cp;
  if (!(den < 0)) return 0;  // not a maximum
  return std::clamp(0.5 * (cm - cp) / den, -0.5, 0.5);
}

// Solves the small dense system A x = b (Gaussian elimination with partial pivoting).
std::vector<double> solve(std::vector<double> A, std::vector<double> b) {
  const int n = static_cast<int>(b.size());
  for (int c = 0; c < n; ++c) {
    int piv = c;
    for (int r = c + 1; r < n; ++r)
      if (std::abs(A[r * n + c]) > std::abs(A[piv * n + c])) piv = r;
    if (std::abs(A[piv * n + c]) < 1e-300) throw std::runtime_error("slice align: singular system");
    if (piv != c) {
      for (int k = 0; k < n; ++k) std::swap(A[c * n + k], A[piv * n + k]);
      std::swap(b[c], b[piv]);
    }
    for (int r = c + 1; r < n; ++r) {
      const double f = A[r * n + c] / A[c * n + c];
      if (f == 0) continue;
      for (int k = c; k < n; ++k) A[r * n + k] -= f * A[c * n + k];
      b[r] -= f * b[c];
    }
  }
  std::vector<double> x(n);
  for (int r = n - 1; r >= 0; --r) {
    double s = b[r];
    for (int k = r + 1; k < n; ++k) s -= A[r * n + k] * x[k];
    x[r] = s / A[r * n + r];
  }
  return x;
}

}  // namespace

nlohmann::ordered_json SliceShifts::to_json() const {
  nlohmann::ordered_json j;
  j["format"] = "cathflow-slice-shifts";
  j["version"] = 1;
  j["convention"] =
      "shift_mm[k] = [along +i (image row direction), along +j]: the anatomy of slice k is "
      "displaced by this relative to the anchor slice; the corrected volume moves it back";
  j["anchor"] = anchor;
  j["region_centre_px"] = {region_centre_px[0], region_centre_px[1]};
  nlohmann::ordered_json s = nlohmann::ordered_json::array();
  for (const auto& v : shift_mm) s.push_back({v[0], v[1]});
  j["shift_mm"] = s;
  nlohmann::ordered_json p = nlohmann::ordered_json::array();
  for (const auto& q : pairs)
    p.push_back({{"a", q.a}, {"b", q.b}, {"d_mm", {q.d_mm[0], q.d_mm[1]}}, {"ncc", q.ncc}});
  j["pairs"] = p;
  return j;
}

SliceShifts estimate_slice_shifts(const std::vector<const Volume*>& phases,
                                  const SliceAlignOptions& o) {
  if (phases.empty() || !phases[0]) throw std::invalid_argument("slice align: no phases");
  const VolumeGeometry& g = phases[0]->geom;
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  for (const Volume* v : phases)
    if (!v || v->geom.size != g.size || v->voxels.size() != g.voxel_count())
      throw std::invalid_argument(
          "slice align: the phases differ in size; expected one geometry for the whole set");
  SliceShifts out;
  out.anchor = o.anchor >= 0 ? std::min(o.anchor, nz - 1) : (nz - 1) / 2;
  out.shift_mm.assign(nz, {0.0, 0.0});
  if (nz < 2) return out;

  // Feature per slice: the temporal standard deviation (or the mean with fewer than 3 phases);
  // "deviation": each phase minus the slice's temporal mean (a stack of images).
  const std::size_t per = static_cast<std::size_t>(nx) * ny;
  const double np = static_cast<double>(phases.size());
  std::vector<Image> feat(nz, Image(per, 0.0));
  std::vector<std::vector<Image>> stack(nz);
  for (int k = 0; k < nz; ++k) {
    Image mean(per, 0.0), sq(per, 0.0);
    for (const Volume* v : phases) {
      const float* s = v->voxels.data() + per * k;
      for (std::size_t i = 0; i < per; ++i) {
        mean[i] += s[i];
        sq[i] += double(s[i]) * s[i];
      }
    }
    for (std::size_t i = 0; i < per; ++i) {
      mean[i] /= np;
      feat[k][i] =
          phases.size() >= 3 ? std::sqrt(std::max(0.0, sq[i] / np - mean[i] * mean[i])) : mean[i];
    }
    if (o.feature == "deviation") {
      for (const Volume* v : phases) {
        const float* s = v->voxels.data() + per * k;
        Image d(per);
        for (std::size_t i = 0; i < per; ++i) d[i] = s[i] - mean[i];
        gaussian_smooth(d, nx, ny, o.smooth_px);
        stack[k].push_back(std::move(d));
      }
    } else if (o.feature == "mean") {
      stack[k].push_back(mean);
      gaussian_smooth(stack[k][0], nx, ny, o.smooth_px);
    }
    gaussian_smooth(feat[k], nx, ny, o.smooth_px);
    if (stack[k].empty()) stack[k].push_back(feat[k]);
  }
  // Region: centred on the squared-feature centroid of the stack (the moving heart).
  double wi = 0, wj = 0, w = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double f = feat[k][static_cast<std::size_t>(j) * nx + i];
        wi += f * f * i;
        wj += f * f * j;
        w += f * f;
      }
  const double ci = w > 0 ? wi / w : 0.5 * (nx - 1), cj = w > 0 ? wj / w : 0.5 * (ny - 1);
  out.region_centre_px = {ci, cj};
  const int ri = std::max(4, static_cast<int>(std::round(o.region_mm / g.spacing[0])));
  const int rj = std::max(4, static_cast<int>(std::round(o.region_mm / g.spacing[1])));
  const Region reg{std::max(0, static_cast<int>(std::round(ci)) - ri),
                   std::min(nx - 1, static_cast<int>(std::round(ci)) + ri),
                   std::max(0, static_cast<int>(std::round(cj)) - rj),
                   std::min(ny - 1, static_cast<int>(std::round(cj)) + rj)};
  const int mx = std::max(1, static_cast<int>(std::ceil(o.max_shift_mm / g.spacing[0])));
  const int my = std::max(1, static_cast<int>(std::ceil(o.max_shift_mm / g.spacing[1])));

  // Informative slices: those whose temporal std (inside the region, 95th percentile) stands out
  // from the slice's noise floor (its median std over the whole slice). Slices beyond the heart
  // carry no motion to register; they take the shift of the nearest informative slice.
  out.dynamic.assign(nz, 0.0);
  std::vector<int> use;
  for (int k = 0; k < nz; ++k) {
    std::vector<double> in, all(feat[k]);
    for (int j = reg.j0; j <= reg.j1; ++j)
      for (int i = reg.i0; i <= reg.i1; ++i)
        in.push_back(feat[k][static_cast<std::size_t>(j) * nx + i]);
    std::nth_element(in.begin(), in.begin() + static_cast<long>(0.95 * (in.size() - 1)), in.end());
    std::nth_element(all.begin(), all.begin() + static_cast<long>(all.size() / 2), all.end());
    const double p95 = in[static_cast<std::size_t>(0.95 * (in.size() - 1))],
                 med = all[all.size() / 2];
    out.dynamic[k] = med > 0 ? p95 / med : (p95 > 0 ? 1e9 : 0);
    if (phases.size() < 3 || out.dynamic[k] >= o.min_dynamic) use.push_back(k);
  }
  out.informative = use;
  if (use.size() < 2) return out;  // nothing to register

  // Registers stack[k] to a target stack: the shift d (px) maximising NCC(target(x), F_k(x + d)).
  auto register_to = [&](const std::vector<Image>& target, int k, double& best) {
    std::vector<double> c((2 * mx + 1) * (2 * my + 1));
    auto at = [&](int dx, int dy) -> double& { return c[(dy + my) * (2 * mx + 1) + dx + mx]; };
    int bx = 0, by = 0;
    best = -2;
    for (int dy = -my; dy <= my; ++dy)
      for (int dx = -mx; dx <= mx; ++dx) {
        const double v = at(dx, dy) = ncc(target, stack[k], nx, ny, reg, dx, dy);
        if (v > best) best = v, bx = dx, by = dy;
      }
    double fx = bx, fy = by;
    if (bx > -mx && bx < mx) fx += parabola_offset(at(bx - 1, by), best, at(bx + 1, by));
    if (by > -my && by < my) fy += parabola_offset(at(bx, by - 1), best, at(bx, by + 1));
    return std::array<double, 2>{fx, fy};
  };

  // Pairwise measurements (k, k+1) and (k, k+2): diagnostics, and the "pairs" method.
  const int nu = static_cast<int>(use.size());
  for (int step : {1, 2})
    for (int a = 0; a + step < nu; ++a) {
      double best = 0;
      const auto d = register_to(stack[use[a]], use[a + step], best);
      out.pairs.push_back(
          {use[a], use[a + step], {d[0] * g.spacing[0], d[1] * g.spacing[1]}, best});
    }
  // Uninformative slices follow the nearest informative one.
  auto nearest_used = [&](int k) {
    int best = use[0];
    for (int u : use)
      if (std::abs(u - k) < std::abs(best - k)) best = u;
    return best;
  };

  if (o.method == "centres") {
    // The LV blood pool of each slice: a bright disc. Edge pixels of the temporal mean vote along
    // their gradient (towards the brighter side) for centres 4..40 mm away, weighted by the
    // gradient magnitude and by how much the pixel moves (temporal std): the votes of the
    // beating LV's endocardium meet at its centre. The anchor slice takes the strongest peak
    // within region_mm / 2 of the region centre; each further slice the strongest peak within
    // max_shift_mm of its neighbour's centre. Sub-pixel: the vote centroid around the peak.
    std::vector<std::array<double, 2>> centre(nz, {ci, cj});
    std::vector<double> strength(nz, 0.0);
    auto votes = [&](int k) {
      // The first phase (end diastole: the R-wave trigger), where the LV is largest; the
      // temporal mean would mix the LV of basal slices with the atrium that replaces it in
      // systole.
      Image mean(per, 0.0);
      {
        const float* q = phases[0]->voxels.data() + per * k;
        for (std::size_t i = 0; i < per; ++i) mean[i] = q[i];
      }
      grey_close(mean, nx, ny, static_cast<int>(std::lround(o.close_mm / g.spacing[0])));
      gaussian_smooth(mean, nx, ny, std::max(1.0, o.smooth_px));
      Image acc(per, 0.0);
      std::vector<double> mags;
      for (int j = reg.j0 + 1; j < reg.j1; ++j)
        for (int i = reg.i0 + 1; i < reg.i1; ++i) {
          auto M = [&](int a, int b) { return mean[static_cast<std::size_t>(b) * nx + a]; };
          const double gx = 0.5 * (M(i + 1, j) - M(i - 1, j)),
                       gy = 0.5 * (M(i, j + 1) - M(i, j - 1));
          mags.push_back(std::hypot(gx, gy));
        }
      if (mags.empty()) return acc;
      std::vector<double> sorted = mags;
      std::nth_element(sorted.begin(),
                       sorted.begin() + static_cast<long>(0.85 * (sorted.size() - 1)),
                       sorted.end());
      const double thr = sorted[static_cast<std::size_t>(0.85 * (sorted.size() - 1))];
      const double r0 = o.min_radius_mm / g.spacing[0], r1 = 40.0 / g.spacing[0];
      for (int j = reg.j0 + 1; j < reg.j1; ++j)
        for (int i = reg.i0 + 1; i < reg.i1; ++i) {
          auto M = [&](int a, int b) { return mean[static_cast<std::size_t>(b) * nx + a]; };
          const double gx = 0.5 * (M(i + 1, j) - M(i - 1, j)),
                       gy = 0.5 * (M(i, j + 1) - M(i, j - 1));
          const double mag = std::hypot(gx, gy);
          if (mag <= thr || mag == 0) continue;
          const double w =
              mag * std::pow(feat[k][static_cast<std::size_t>(j) * nx + i], o.motion_weight);
          const double ux = gx / mag, uy = gy / mag;
          // Towards the brighter side (the endocardium of the blood pool) and, with
          // o.epicardial_votes, away from it (the epicardium around the dark myocardium).
          for (const double sgn : {1.0, -1.0}) {
            const double ws = sgn > 0 ? w : w * o.epicardial_votes;
            if (ws <= 0) continue;
            for (double r = r0; r <= r1; r += 0.5) {
              const int a = static_cast<int>(std::lround(i + sgn * r * ux));
              const int b = static_cast<int>(std::lround(j + sgn * r * uy));
              if (a < 0 || a >= nx || b < 0 || b >= ny) break;
              acc[static_cast<std::size_t>(b) * nx + a] += ws;
            }
          }
        }
      gaussian_smooth(acc, nx, ny, 2.0);
      return acc;
    };
    // The strongest vote peak within radius_px of (pi, pj), never farther than 2 max_shift_mm
    // from the anchor's centre (ca): the LV does not wander across the chest between slices.
    std::array<double, 2> ca{ci, cj};
    auto peak_near = [&](const Image& acc, double pi, double pj, double radius_px, int k) {
      int bi = static_cast<int>(std::lround(pi)), bj = static_cast<int>(std::lround(pj));
      double best = -1;
      const double lim = 2 * o.max_shift_mm / g.spacing[0];
      for (int j = std::max(0, static_cast<int>(pj - radius_px));
           j <= std::min(ny - 1, static_cast<int>(pj + radius_px)); ++j)
        for (int i = std::max(0, static_cast<int>(pi - radius_px));
             i <= std::min(nx - 1, static_cast<int>(pi + radius_px)); ++i) {
          const double d = std::hypot(i - pi, j - pj);
          if (d > radius_px || std::hypot(i - ca[0], j - ca[1]) > lim) continue;
          const double raw = acc[static_cast<std::size_t>(j) * nx + i];
          if (raw > best) best = raw, bi = i, bj = j;
        }
      // Sub-pixel: centroid of the accumulator above half the peak, within 3 px.
      double si = 0, sj = 0, sw = 0;
      for (int j = std::max(0, bj - 3); j <= std::min(ny - 1, bj + 3); ++j)
        for (int i = std::max(0, bi - 3); i <= std::min(nx - 1, bi + 3); ++i) {
          const double v = acc[static_cast<std::size_t>(j) * nx + i] - 0.5 * best;
          if (v <= 0) continue;
          si += v * i;
          sj += v * j;
          sw += v;
        }
      strength[k] = best;
      return sw > 0 ? std::array<double, 2>{si / sw, sj / sw}
                    : std::array<double, 2>{double(bi), double(bj)};
    };
    const int anchor_k = nearest_used(out.anchor);
    std::vector<Image> acc(nz);
    for (int u : use) acc[u] = votes(u);
    const double reach = o.max_shift_mm / g.spacing[0];
    const int au = static_cast<int>(std::find(use.begin(), use.end(), anchor_k) - use.begin());
    if (o.track == "greedy") {
      ca = {ci, cj};
      centre[anchor_k] =
          peak_near(acc[anchor_k], ci, cj, 0.5 * o.region_mm / g.spacing[0], anchor_k);
      ca = centre[anchor_k];
      for (int u = au + 1; u < nu; ++u)
        centre[use[u]] =
            peak_near(acc[use[u]], centre[use[u - 1]][0], centre[use[u - 1]][1], reach, use[u]);
      for (int u = au - 1; u >= 0; --u)
        centre[use[u]] =
            peak_near(acc[use[u]], centre[use[u + 1]][0], centre[use[u + 1]][1], reach, use[u]);
    } else {
      // "path": the best sequence of vote peaks through the stack (dynamic programming over the
      // strongest local maxima of each slice within region_mm / 2 of the region centre): the
      // sum of the peaks' strengths (each slice's relative to its strongest) minus a penalty
      // (jump / max_shift_mm)^2 between neighbouring slices. A single greedy step can follow a
      // neighbouring structure; the whole path cannot without paying for it.
      const double rad = 0.5 * o.region_mm / g.spacing[0];
      struct Cand {
        double i, j, score;
      };
      std::vector<std::vector<Cand>> cand(nu);
      ca = {ci, cj};
      for (int u = 0; u < nu; ++u) {
        const Image& a = acc[use[u]];
        double top = 0;
        std::vector<Cand> all;
        for (int j = std::max(1, static_cast<int>(cj - rad));
             j < std::min(ny - 1, static_cast<int>(cj + rad)); ++j)
          for (int i = std::max(1, static_cast<int>(ci - rad));
               i < std::min(nx - 1, static_cast<int>(ci + rad)); ++i) {
            if (std::hypot(i - ci, j - cj) > rad) continue;
            const double v = a[static_cast<std::size_t>(j) * nx + i];
            bool peak = v > 0;
            for (int dj = -1; dj <= 1 && peak; ++dj)
              for (int di = -1; di <= 1 && peak; ++di)
                if ((di || dj) && a[static_cast<std::size_t>(j + dj) * nx + i + di] > v)
                  peak = false;
            if (peak) all.push_back({double(i), double(j), v}), top = std::max(top, v);
          }
        std::sort(all.begin(), all.end(),
                  [](const Cand& x, const Cand& y) { return x.score > y.score; });
        if (all.size() > 8) all.resize(8);
        for (auto& c : all) c.score = top > 0 ? c.score / top : 0;
        if (all.empty()) all.push_back({ci, cj, 0});
        cand[u] = all;
      }
      std::vector<std::vector<double>> best(nu);
      std::vector<std::vector<int>> from(nu);
      for (int u = 0; u < nu; ++u) {
        best[u].assign(cand[u].size(), 0);
        from[u].assign(cand[u].size(), -1);
        for (std::size_t c = 0; c < cand[u].size(); ++c) {
          double b = u == 0 ? 0 : -1e300;
          for (std::size_t q = 0; u > 0 && q < cand[u - 1].size(); ++q) {
            const double d =
                std::hypot(cand[u][c].i - cand[u - 1][q].i, cand[u][c].j - cand[u - 1][q].j) /
                reach;
            const double v = best[u - 1][q] - o.smoothness * d * d;
            if (v > b) b = v, from[u][c] = static_cast<int>(q);
          }
          best[u][c] = b + cand[u][c].score;
        }
      }
      int c = static_cast<int>(std::max_element(best[nu - 1].begin(), best[nu - 1].end()) -
                               best[nu - 1].begin());
      for (int u = nu - 1; u >= 0; --u) {
        ca = {cand[u][c].i, cand[u][c].j};  // sub-pixel refinement only, no limit around it
        centre[use[u]] = peak_near(acc[use[u]], cand[u][c].i, cand[u][c].j, 1.5, use[u]);
        c = from[u][c];
      }
    }
    out.lv_centre_px.assign(nz, {0.0, 0.0});
    for (int u : use) out.lv_centre_px[u] = centre[u];
    std::vector<std::array<double, 2>> d(nu);
    for (int u = 0; u < nu; ++u)
      d[u] = {centre[use[u]][0] - centre[anchor_k][0], centre[use[u]][1] - centre[anchor_k][1]};
    if (o.keep_trend) remove_trend(d);  // only the jitter about the fitted axis
    for (int k = 0; k < nz; ++k) {
      const int u =
          static_cast<int>(std::find(use.begin(), use.end(), nearest_used(k)) - use.begin());
      const int ua = au;
      out.shift_mm[k] = {(d[u][0] - d[ua][0]) * g.spacing[0], (d[u][1] - d[ua][1]) * g.spacing[1]};
    }
    return out;
  }

  if (o.method == "pairs") {
    // Least squares: s_b - s_a = d for every pair, weighted by its correlation; s_anchor = 0.
    std::vector<double> N(static_cast<std::size_t>(nz) * nz, 0.0), bx(nz, 0.0), by(nz, 0.0);
    for (const auto& p : out.pairs) {
      const double wt = std::pow(std::max(p.ncc, 0.05), 2) * (p.b - p.a == 1 ? 1.0 : 0.5);
      N[p.a * nz + p.a] += wt;
      N[p.b * nz + p.b] += wt;
      N[p.a * nz + p.b] -= wt;
      N[p.b * nz + p.a] -= wt;
      bx[p.b] += wt * p.d_mm[0];
      bx[p.a] -= wt * p.d_mm[0];
      by[p.b] += wt * p.d_mm[1];
      by[p.a] -= wt * p.d_mm[1];
    }
    const int anchor = nearest_used(out.anchor);
    for (int k = 0; k < nz; ++k)
      if (std::find(use.begin(), use.end(), k) == use.end() || k == anchor) {
        for (int c = 0; c < nz; ++c) N[k * nz + c] = c == k ? 1.0 : 0.0;
        bx[k] = by[k] = 0;
      }
    const std::vector<double> sx = solve(N, bx), sy = solve(N, by);
    for (int k = 0; k < nz; ++k) out.shift_mm[k] = {sx[nearest_used(k)], sy[nearest_used(k)]};
    return out;
  }

  // "neighbours": each slice registered to the average of its two neighbours as currently
  // aligned (at the ends, their linear extrapolation), iterated to convergence. Anatomy that
  // changes linearly from slice to slice (tapering ventricles) cancels in the average, so only
  // the breath-hold jitter is measured; a linear trend across the stack is indistinguishable
  // from an oblique heart and is left as it is (the gauge: zero mean, zero slope; then the
  // anchor is moved to zero).
  std::vector<std::array<double, 2>> s(nu, {0.0, 0.0});  // px, per informative slice
  std::vector<double> fit(nu, 0.0);
  for (int it = 0; it < o.iterations; ++it) {
    std::vector<std::vector<Image>> aligned(nu);
    for (int u = 0; u < nu; ++u)
      for (const Image& f : stack[use[u]])
        aligned[u].push_back(resample(f, nx, ny, s[u][0], s[u][1]));
    std::vector<std::array<double, 2>> next(nu);
    for (int u = 0; u < nu; ++u) {
      std::vector<Image> target(stack[use[u]].size(), Image(per, 0.0));
      auto add = [&](int n, double w) {
        for (std::size_t t = 0; t < target.size(); ++t)
          for (std::size_t i = 0; i < per; ++i) target[t][i] += w * aligned[n][t][i];
      };
      if (u > 0 && u + 1 < nu) {
        add(u - 1, 0.5);
        add(u + 1, 0.5);
      } else if (nu >= 3) {
        const int n1 = u == 0 ? 1 : nu - 2, n2 = u == 0 ? 2 : nu - 3;
        add(n1, 2.0);
        add(n2, -1.0);
      } else {
        add(u == 0 ? 1 : 0, 1.0);
      }
      next[u] = register_to(target, use[u], fit[u]);
    }
    remove_trend(next);
    double change = 0;
    for (int u = 0; u < nu; ++u)
      change = std::max({change, std::abs(next[u][0] - s[u][0]), std::abs(next[u][1] - s[u][1])});
    s = next;
    if (change < 0.01) break;
  }
  const int anchor =
      static_cast<int>(std::find(use.begin(), use.end(), nearest_used(out.anchor)) - use.begin());
  out.fit_ncc.assign(nz, 0.0);
  for (int k = 0; k < nz; ++k) {
    const int u =
        static_cast<int>(std::find(use.begin(), use.end(), nearest_used(k)) - use.begin());
    out.shift_mm[k] = {(s[u][0] - s[anchor][0]) * g.spacing[0],
                       (s[u][1] - s[anchor][1]) * g.spacing[1]};
    if (use[u] == k) out.fit_ncc[k] = fit[u];
  }
  return out;
}

Volume apply_slice_shifts(const Volume& v, const SliceShifts& s) {
  const VolumeGeometry& g = v.geom;
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  if (static_cast<int>(s.shift_mm.size()) != nz)
    throw std::invalid_argument("slice align: " + std::to_string(s.shift_mm.size()) +
                                " shifts for " + std::to_string(nz) + " slices");
  Volume out = v;
  for (int k = 0; k < nz; ++k) {
    const double di = s.shift_mm[k][0] / g.spacing[0], dj = s.shift_mm[k][1] / g.spacing[1];
    if (di == 0 && dj == 0) continue;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double x = std::clamp(i + di, 0.0, nx - 1.0), y = std::clamp(j + dj, 0.0, ny - 1.0);
        const int x0 = std::min(static_cast<int>(x), nx - 2 < 0 ? 0 : nx - 2);
        const int y0 = std::min(static_cast<int>(y), ny - 2 < 0 ? 0 : ny - 2);
        const int x1 = std::min(x0 + 1, nx - 1), y1 = std::min(y0 + 1, ny - 1);
        const double fx = x - x0, fy = y - y0;
        const double val = (1 - fy) * ((1 - fx) * v.at(x0, y0, k) + fx * v.at(x1, y0, k)) +
                           fy * ((1 - fx) * v.at(x0, y1, k) + fx * v.at(x1, y1, k));
        out.voxels[g.index(i, j, k)] = static_cast<float>(val);
      }
  }
  return out;
}

}  // namespace cathflow::segmentation
