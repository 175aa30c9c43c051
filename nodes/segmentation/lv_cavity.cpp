// nodes/segmentation/lv_cavity.cpp — automatic LV localisation and segmentation on bright-blood
// cine short-axis stacks; the method is described in lv_cavity.hpp.
//
// [SECTION] slice access and small helpers
// [SECTION] localisation (candidates, grouping across slices)
// [SECTION] ray contours (edges, leak control, ellipse clamp)
// [SECTION] propagation over slices, temporal smoothing, basal rule, rasterising
// [SECTION] the seed figure
#include "nodes/segmentation/lv_cavity.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "core/sys/format.hpp"
#include "nodes/segmentation/binary_ops.hpp"

namespace cathflow::segmentation {
namespace {

// ---------------------------------------------------------------------------------------------
// [SECTION] slice access and small helpers

constexpr int kRays = 64;

constexpr double kPi = std::numbers::pi;

// One slice of one phase as a float image (a view on the volume's voxels, never written).
cv::Mat slice_view(const Volume& v, int k) {
  const auto& s = v.geom.size;
  auto* p = const_cast<float*>(v.voxels.data()) + static_cast<std::size_t>(k) * s[0] * s[1];
  return cv::Mat(s[1], s[0], CV_32F, p);
}

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0;
  const std::size_t i =
      std::min(v.size() - 1, static_cast<std::size_t>(q / 100.0 * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  return v[i];
}

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n), v.end());
  double m = v[n];
  if (v.size() % 2 == 0) {
    m = (m + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n))) / 2;
  }
  return m;
}

// An elliptic structuring element of `mm` radius for pixel spacings (sx, sy).
cv::Mat disk(double mm, double sx, double sy) {
  const int rx = std::max(1, static_cast<int>(std::lround(mm / sx)));
  const int ry = std::max(1, static_cast<int>(std::lround(mm / sy)));
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * rx + 1, 2 * ry + 1});
}

struct Pt {
  double x = 0, y = 0;  // in-plane mm: x = column * sx, y = row * sy
};

double polygon_area(const std::vector<Pt>& p) {
  double a = 0;
  for (std::size_t i = 0, n = p.size(); i < n; ++i) {
    const Pt& q = p[i];
    const Pt& r = p[(i + 1) % n];
    a += q.x * r.y - r.x * q.y;
  }
  return std::abs(a) / 2;
}

Pt centroid(const std::vector<Pt>& p) {  // mean of the vertices (rays are evenly spread)
  Pt c;
  for (const Pt& q : p) {
    c.x += q.x;
    c.y += q.y;
  }
  if (!p.empty()) {
    c.x /= static_cast<double>(p.size());
    c.y /= static_cast<double>(p.size());
  }
  return c;
}

// Circular filter of a ray function with window +-w.
template <class F>
std::vector<double> circ_filter(const std::vector<double>& r, int w, F f) {
  const int n = static_cast<int>(r.size());
  std::vector<double> out(r.size()), win;
  for (int i = 0; i < n; ++i) {
    win.clear();
    for (int d = -w; d <= w; ++d) win.push_back(r[static_cast<std::size_t>(((i + d) % n + n) % n)]);
    out[static_cast<std::size_t>(i)] = f(win);
  }
  return out;
}
double vmax(const std::vector<double>& w) {
  return *std::max_element(w.begin(), w.end());
}
double vmin(const std::vector<double>& w) {
  return *std::min_element(w.begin(), w.end());
}
double vmed(const std::vector<double>& w) {
  return median(w);
}

// Fills rays where ok is false by circular linear interpolation between good rays.
std::vector<double> fill_rays(const std::vector<double>& r, const std::vector<bool>& ok) {
  const int n = static_cast<int>(r.size());
  std::vector<double> out(r);
  if (std::find(ok.begin(), ok.end(), true) == ok.end()) return out;
  auto at = [n](int i) { return static_cast<std::size_t>((i % n + n) % n); };
  for (int i = 0; i < n; ++i) {
    if (ok[at(i)]) continue;
    int dp = 1, dn = 1;
    while (!ok[at(i - dp)]) ++dp;
    while (!ok[at(i + dn)]) ++dn;
    const double rp = r[at(i - dp)], rn = r[at(i + dn)];
    out[at(i)] = rp + (rn - rp) * dp / static_cast<double>(dp + dn);
  }
  return out;
}

double ray_angle(int i) {
  return 2 * kPi * i / kRays;
}

std::vector<Pt> rays_to_polygon(const Pt& c, const std::vector<double>& r) {
  std::vector<Pt> p(r.size());
  for (int i = 0; i < kRays; ++i)
    p[static_cast<std::size_t>(i)] = {
        c.x + r[static_cast<std::size_t>(i)] * std::cos(ray_angle(i)),
        c.y + r[static_cast<std::size_t>(i)] * std::sin(ray_angle(i))};
  return p;
}

// Radius of a star-shaped polygon about c along each ray (periodic interpolation in angle).
std::vector<double> polygon_radii(const std::vector<Pt>& poly, const Pt& c) {
  std::vector<std::pair<double, double>> ar;
  for (const Pt& q : poly) {
    double a = std::atan2(q.y - c.y, q.x - c.x);
    if (a < 0) a += 2 * kPi;
    ar.emplace_back(a, std::hypot(q.x - c.x, q.y - c.y));
  }
  std::sort(ar.begin(), ar.end());
  std::vector<double> out(kRays);
  const std::size_t n = ar.size();
  for (int i = 0; i < kRays; ++i) {
    const double t = ray_angle(i);
    // first vertex at or after t
    std::size_t j = static_cast<std::size_t>(
        std::lower_bound(ar.begin(), ar.end(), std::make_pair(t, -1.0)) - ar.begin());
    const auto& hi = j < n ? ar[j] : std::make_pair(ar[0].first + 2 * kPi, ar[0].second);
    const auto& lo =
        j > 0 ? ar[j - 1] : std::make_pair(ar[n - 1].first - 2 * kPi, ar[n - 1].second);
    const double span = hi.first - lo.first;
    const double f = span > 1e-12 ? (t - lo.first) / span : 0;
    out[static_cast<std::size_t>(i)] = lo.second + f * (hi.second - lo.second);
  }
  return out;
}

std::vector<Pt> convex_hull(std::vector<Pt> p) {
  std::sort(p.begin(), p.end(),
            [](const Pt& a, const Pt& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  if (p.size() < 3) return p;
  auto cr = [](const Pt& o, const Pt& a, const Pt& b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  std::vector<Pt> h(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cr(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cr(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  return h;
}

// Pixels whose centres lie inside the polygon (in-plane mm) get `value`.
void rasterise(const std::vector<Pt>& poly, double sx, double sy, int nx, int ny, std::uint8_t* out,
               std::uint8_t value) {
  if (poly.size() < 3) return;
  double ymin = 1e300, ymax = -1e300;
  for (const Pt& q : poly) {
    ymin = std::min(ymin, q.y);
    ymax = std::max(ymax, q.y);
  }
  const int j0 = std::max(0, static_cast<int>(std::ceil(ymin / sy)));
  const int j1 = std::min(ny - 1, static_cast<int>(std::floor(ymax / sy)));
  std::vector<double> xs;
  for (int j = j0; j <= j1; ++j) {
    const double y = j * sy;
    xs.clear();
    for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
      const Pt& a = poly[i];
      const Pt& b = poly[(i + 1) % n];
      if ((a.y <= y && b.y > y) || (b.y <= y && a.y > y))
        xs.push_back(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
    }
    std::sort(xs.begin(), xs.end());
    for (std::size_t q = 0; q + 1 < xs.size(); q += 2) {
      const int i0 = std::max(0, static_cast<int>(std::ceil(xs[q] / sx)));
      const int i1 = std::min(nx - 1, static_cast<int>(std::floor(xs[q + 1] / sx)));
      for (int i = i0; i <= i1; ++i) out[static_cast<std::size_t>(j) * nx + i] = value;
    }
  }
}

void check_stack(const std::vector<const Volume*>& phases) {
  if (phases.empty()) throw std::invalid_argument("LV localisation: no phase volumes");
  const auto& g = phases[0]->geom;
  for (std::size_t p = 0; p < phases.size(); ++p) {
    if (phases[p]->geom.size != g.size)
      throw std::invalid_argument(
          "LV segmentation: phase " + std::to_string(p) + " is " +
          std::to_string(phases[p]->geom.size[0]) + "x" + std::to_string(phases[p]->geom.size[1]) +
          "x" + std::to_string(phases[p]->geom.size[2]) + ", expected the size of phase 0");
    if (phases[p]->voxels.size() != g.voxel_count())
      throw std::invalid_argument("LV segmentation: phase " + std::to_string(p) +
                                  " has a voxel count that does not match its size");
  }
  if (g.size[0] < 16 || g.size[1] < 16)
    throw std::invalid_argument("LV segmentation: slices of " + std::to_string(g.size[0]) + "x" +
                                std::to_string(g.size[1]) +
                                " pixels are too small (expected at least 16x16)");
}

// ---------------------------------------------------------------------------------------------
// [SECTION] localisation

struct Candidate {
  int slice = 0;
  double cx = 0, cy = 0;  // pixel centroid
  double area_cm2 = 0, circ = 0, dark = 0, change = 0, score = 0;
};

std::vector<Candidate> slice_candidates(const std::vector<const Volume*>& phases, int k) {
  const auto& g = phases[0]->geom;
  const int nx = g.size[0], ny = g.size[1];
  const double sx = g.spacing[0], sy = g.spacing[1];
  cv::Mat mean = cv::Mat::zeros(ny, nx, CV_32F);
  for (const Volume* v : phases) mean += slice_view(*v, k);
  mean /= static_cast<double>(phases.size());
  double mx = 0;
  cv::minMaxLoc(mean, nullptr, &mx);
  if (mx <= 0) return {};
  std::vector<float> fov;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (mean.at<float>(j, i) > 0.05 * mx) fov.push_back(mean.at<float>(j, i));
  const double scale = percentile(fov, 99);
  if (scale <= 0) return {};
  cv::Mat im = mean / scale;
  cv::Mat fov8(1, static_cast<int>(fov.size()), CV_8U);
  for (std::size_t i = 0; i < fov.size(); ++i)
    fov8.at<std::uint8_t>(0, static_cast<int>(i)) =
        cv::saturate_cast<std::uint8_t>(fov[i] / scale * 255.0);
  cv::Mat dummy;
  const double t0 = cv::threshold(fov8, dummy, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU) / 255.0;
  // A second Otsu level among the pixels above the first: where the body itself is bright (fat,
  // fluid, little coil fall-off) the first level only separates the body from the air, the second
  // one the blood from the tissue.
  std::vector<std::uint8_t> upper;
  for (int i = 0; i < fov8.cols; ++i)
    if (fov8.at<std::uint8_t>(0, i) > t0 * 255) upper.push_back(fov8.at<std::uint8_t>(0, i));
  double t1 = t0;
  if (upper.size() > 16) {
    cv::Mat up(1, static_cast<int>(upper.size()), CV_8U, upper.data());
    t1 = cv::threshold(up, dummy, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU) / 255.0;
  }
  std::vector<double> levels{0.8 * t0, t0, 1.2 * t0, 1.4 * t0};
  if (t1 > 1.5 * t0) levels.insert(levels.end(), {0.9 * t1, t1});
  std::vector<cv::Mat> ph;
  for (const Volume* v : phases) ph.push_back(slice_view(*v, k) / scale);

  std::vector<Candidate> out;
  const cv::Mat band_outer = disk(8, sx, sy), band_inner = disk(2, sx, sy), grow = disk(4, sx, sy);
  for (double t : levels) {
    cv::Mat m = im > t;
    for (double ro : {2.0, 4.0, 6.0}) {
      cv::Mat mo;
      cv::morphologyEx(m, mo, cv::MORPH_OPEN, disk(ro, sx, sy));
      cv::Mat lab, stats, cent;
      const int n = cv::connectedComponentsWithStats(mo, lab, stats, cent, 4, CV_32S);
      for (int c = 1; c < n; ++c) {
        const double area = stats.at<int>(c, cv::CC_STAT_AREA) * sx * sy / 100.0;  // cm²
        if (area < 3 || area > 100) continue;
        // Work in the component's box grown by 9 mm.
        const int mxp = static_cast<int>(std::ceil(9 / sx)) + 1,
                  myp = static_cast<int>(std::ceil(9 / sy)) + 1;
        cv::Rect box(stats.at<int>(c, cv::CC_STAT_LEFT) - mxp,
                     stats.at<int>(c, cv::CC_STAT_TOP) - myp,
                     stats.at<int>(c, cv::CC_STAT_WIDTH) + 2 * mxp,
                     stats.at<int>(c, cv::CC_STAT_HEIGHT) + 2 * myp);
        box &= cv::Rect(0, 0, nx, ny);
        cv::Mat comp = lab(box) == c;
        std::vector<std::vector<cv::Point>> cs;
        cv::findContours(comp.clone(), cs, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
        if (cs.empty()) continue;
        const auto& ct = *std::max_element(
            cs.begin(), cs.end(), [](const auto& a, const auto& b) { return a.size() < b.size(); });
        double per = 0;  // mm
        for (std::size_t i = 0; i < ct.size(); ++i) {
          const cv::Point& a = ct[i];
          const cv::Point& b = ct[(i + 1) % ct.size()];
          per += std::hypot((a.x - b.x) * sx, (a.y - b.y) * sy);
        }
        if (per <= 0) continue;
        const double circ = std::min(1.0, 4 * kPi * area * 100 / (per * per));
        cv::Mat d1, d2;
        cv::dilate(comp, d1, band_outer);
        cv::dilate(comp, d2, band_inner);
        cv::Mat band = d1 & ~d2;
        const cv::Mat imb = im(box);
        const int nb = cv::countNonZero(band);
        if (nb == 0) continue;
        const double dark = cv::countNonZero(band & (imb < t)) / static_cast<double>(nb);
        // Blood area over the cycle, within the component grown by 4 mm.
        cv::Mat region;
        cv::dilate(comp, region, grow);
        double amin = 1e300, amax = 0;
        for (const cv::Mat& pm : ph) {
          const double a = cv::countNonZero(region & (pm(box) > t));
          amin = std::min(amin, a);
          amax = std::max(amax, a);
        }
        const double change = amax > 0 ? (amax - amin) / amax : 0;
        Candidate cd;
        cd.slice = k;
        cd.cx = cent.at<double>(c, 0);
        cd.cy = cent.at<double>(c, 1);
        cd.area_cm2 = area;
        cd.circ = circ;
        cd.dark = dark;
        cd.change = change;
        // The cycle's area change only counts when the phases sample the cycle (>= 6 phases).
        const double beat = phases.size() >= 6 ? std::clamp(change / 0.15, 0.2, 1.0) : 1.0;
        cd.score = circ * circ * dark * dark * std::min(1.0, area / 10.0) * beat;
        out.push_back(cd);
      }
    }
  }
  return out;
}

}  // namespace

std::vector<LvSeed> locate_lv_candidates(const std::vector<const Volume*>& phases,
                                         int max_candidates) {
  check_stack(phases);
  const auto& g = phases[0]->geom;
  const int S = g.size[2];
  const double sx = g.spacing[0], sy = g.spacing[1];
  int k0 = S / 4, k1 = S - S / 4 - 1 + (S % 4 ? 1 : 0);
  k1 = std::min(k1, S - 1);
  if (k1 < k0) k1 = k0;
  std::vector<Candidate> all;
  for (int k = k0; k <= k1; ++k) {
    auto c = slice_candidates(phases, k);
    all.insert(all.end(), c.begin(), c.end());
  }
  if (all.empty())
    throw std::runtime_error(
        "LV localisation: no bright, round region enclosed by darker tissue on slices " +
        std::to_string(k0) + ".." + std::to_string(k1) +
        " (is this a bright-blood cine short-axis stack?); give a seed (param 'seed', patient "
        "mm; " +
        volume_bounds_text(g) + ")");
  // Every candidate's group: the best candidate per slice within 15 mm of it.
  struct Group {
    double total = 0;
    std::vector<const Candidate*> members;
    const Candidate* best = nullptr;
  };
  std::vector<Group> groups;
  for (const Candidate& a : all) {
    Group gr;
    for (int k = k0; k <= k1; ++k) {
      const Candidate* b = nullptr;
      for (const Candidate& x : all)
        if (x.slice == k && std::hypot((x.cx - a.cx) * sx, (x.cy - a.cy) * sy) < 15 &&
            (!b || x.score > b->score))
          b = &x;
      if (b) {
        gr.total += b->score;
        gr.members.push_back(b);
        if (!gr.best || b->score > gr.best->score) gr.best = b;
      }
    }
    if (gr.best && gr.best->score > 0) groups.push_back(std::move(gr));
  }
  if (std::getenv("CATHFLOW_LV_DEBUG")) {  // developer aid: the best candidates
    std::vector<const Candidate*> top;
    for (const Candidate& c : all) top.push_back(&c);
    std::sort(top.begin(), top.end(), [](auto a, auto b) { return a->score > b->score; });
    for (std::size_t i = 0; i < top.size() && i < 12; ++i)
      std::fprintf(stderr,
                   "lv candidate slice %d (%.0f, %.0f) area %.1f circ %.2f dark %.2f change %.2f "
                   "score %.3f\n",
                   top[i]->slice, top[i]->cx, top[i]->cy, top[i]->area_cm2, top[i]->circ,
                   top[i]->dark, top[i]->change, top[i]->score);
  }
  if (groups.empty())
    throw std::runtime_error(
        "LV localisation: no candidate region is enclosed by darker tissue; give a seed (param "
        "'seed', patient mm; " +
        volume_bounds_text(g) + ")");
  std::stable_sort(groups.begin(), groups.end(),
                   [](const Group& a, const Group& b) { return a.total > b.total; });
  // Distinct places: a group whose best member lies within 15 mm of a better group's is the same.
  std::vector<LvSeed> out;
  for (const Group& gr : groups) {
    const Candidate* s = gr.best;
    bool seen = false;
    for (const LvSeed& o : out)
      seen = seen || std::hypot((o.col - s->cx) * sx, (o.row - s->cy) * sy) < 15;
    if (seen) continue;
    LvSeed seed;
    seed.slice = s->slice;
    seed.col = s->cx;
    seed.row = s->cy;
    seed.radius_mm = std::sqrt(s->area_cm2 * 100 / kPi);
    seed.score = gr.total;
    seed.method = "auto";
    seed.patient_mm = g.to_patient({s->cx, s->cy, static_cast<double>(s->slice)});
    for (const Candidate* c : gr.members) seed.group_slices.push_back(c->slice);
    std::sort(seed.group_slices.begin(), seed.group_slices.end());
    out.push_back(std::move(seed));
    if (static_cast<int>(out.size()) >= max_candidates) break;
  }
  return out;
}

LvSeed locate_lv(const std::vector<const Volume*>& phases) {
  return locate_lv_candidates(phases, 1).front();
}

LvSeed locate_lv(const std::vector<Volume>& phases) {
  std::vector<const Volume*> p;
  for (const Volume& v : phases) p.push_back(&v);
  return locate_lv(p);
}

LvSeed user_seed(const Volume& v, const Vec3& patient_mm) {
  const auto& g = v.geom;
  const Vec3 ijk = inverse(g.index_to_patient).transform_point(patient_mm);
  const double tol = 0.5;
  if (ijk.x < -tol || ijk.y < -tol || ijk.z < -tol || ijk.x > g.size[0] - 1 + tol ||
      ijk.y > g.size[1] - 1 + tol || ijk.z > g.size[2] - 1 + tol)
    throw std::invalid_argument("seed (" + num(patient_mm.x) + ", " + num(patient_mm.y) + ", " +
                                num(patient_mm.z) + ") mm lies outside the volume: voxel (" +
                                fixed(ijk.x, 1) + ", " + fixed(ijk.y, 1) + ", " + fixed(ijk.z, 1) +
                                "); " + volume_bounds_text(g));
  LvSeed s;
  s.patient_mm = patient_mm;
  s.slice = std::clamp(static_cast<int>(std::lround(ijk.z)), 0, g.size[2] - 1);
  s.col = ijk.x;
  s.row = ijk.y;
  s.method = "user";
  return s;
}

// ---------------------------------------------------------------------------------------------
// [SECTION] ray contours

namespace {

struct SliceImage {
  cv::Mat im;  // lightly smoothed slice
  double sx = 1, sy = 1;
  float sample(double xmm, double ymm) const {  // bilinear, clamped to the image
    const double x = std::clamp(xmm / sx, 0.0, im.cols - 1.001);
    const double y = std::clamp(ymm / sy, 0.0, im.rows - 1.001);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const double fx = x - x0, fy = y - y0;
    const float* r0 = im.ptr<float>(y0);
    const float* r1 = im.ptr<float>(y0 + 1);
    return static_cast<float>(r0[x0] * (1 - fx) * (1 - fy) + r0[x0 + 1] * fx * (1 - fy) +
                              r1[x0] * (1 - fx) * fy + r1[x0 + 1] * fx * fy);
  }
};

struct RayContour {
  bool ok = false;
  std::vector<Pt> poly;  // kRays points, in-plane mm
  double replaced = 0;   // fraction of rays taken from the reference or the ellipse
  double blood = 0;
  double area_mm2 = 0;
};

// Edge radius along each ray (NaN: no wall found), and the blood level.
std::vector<double> ray_edges(const SliceImage& s, const Pt& c, double R, double& blood) {
  const double step = 0.5 * std::min(s.sx, s.sy);
  const double rmax = std::min(2.5 * R, 80.0);
  const int n = std::max(4, static_cast<int>(rmax / step));
  std::vector<std::vector<float>> prof(kRays, std::vector<float>(static_cast<std::size_t>(n)));
  std::vector<double> inner;
  for (int i = 0; i < kRays; ++i) {
    const double ca = std::cos(ray_angle(i)), sa = std::sin(ray_angle(i));
    for (int j = 0; j < n; ++j) {
      const float v = s.sample(c.x + j * step * ca, c.y + j * step * sa);
      prof[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] = v;
      if (j * step < 0.5 * R) inner.push_back(v);
    }
  }
  const double b = median(inner);
  blood = b;
  const int hold = std::max(1, static_cast<int>(std::lround(1.0 / step)));
  const int j_start = static_cast<int>(0.3 * R / step);
  const int wall_len = static_cast<int>(8.0 / step);
  std::vector<double> radii(kRays, std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < kRays; ++i) {
    const auto& p = prof[static_cast<std::size_t>(i)];
    int e = -1;
    for (int j = j_start; j + hold <= n; ++j) {
      bool below = true;
      for (int q = j; q < j + hold && below; ++q) below = p[static_cast<std::size_t>(q)] < 0.5 * b;
      if (below) {
        e = j;
        break;
      }
    }
    if (e < 0) continue;
    double m = p[static_cast<std::size_t>(e)];
    for (int q = e; q < std::min(n, e + wall_len); ++q)
      m = std::min(m, double(p[static_cast<std::size_t>(q)]));
    const double t = m + 0.25 * (b - m);
    int j = e;
    if (p[static_cast<std::size_t>(j)] <= t) {
      while (j > 0 && p[static_cast<std::size_t>(j - 1)] <= t) --j;
      j = std::max(0, j - 1);
    } else {
      while (j + 1 < n && p[static_cast<std::size_t>(j + 1)] > t) ++j;
    }
    if (j + 1 >= n) continue;
    const double pj = p[static_cast<std::size_t>(j)], pk = p[static_cast<std::size_t>(j + 1)];
    const double frac = pj != pk ? std::clamp((pj - t) / (pj - pk), 0.0, 1.0) : 0.0;
    radii[static_cast<std::size_t>(i)] = (j + frac) * step;
  }
  return radii;
}

// Radius of the ellipse (centre e, semi-axes a >= 0, b >= 0, angle phi) along the ray c + t u.
double ellipse_ray(const cv::RotatedRect& e, const Pt& c, double ux, double uy) {
  const double phi = e.angle * kPi / 180;
  const double a = e.size.width / 2, bb = e.size.height / 2;
  if (a <= 0 || bb <= 0) return std::numeric_limits<double>::quiet_NaN();
  const double cp = std::cos(phi), sp = std::sin(phi);
  const double dx = c.x - e.center.x, dy = c.y - e.center.y;
  // into the ellipse frame
  const double px = (dx * cp + dy * sp) / a, py = (-dx * sp + dy * cp) / bb;
  const double vx = (ux * cp + uy * sp) / a, vy = (-ux * sp + uy * cp) / bb;
  const double A = vx * vx + vy * vy, B = 2 * (px * vx + py * vy), C = px * px + py * py - 1;
  const double disc = B * B - 4 * A * C;
  if (disc < 0 || A <= 0) return std::numeric_limits<double>::quiet_NaN();
  return (-B + std::sqrt(disc)) / (2 * A);
}

RayContour ray_contour(const SliceImage& s, Pt c, const std::vector<Pt>* ref, double ref_r) {
  RayContour out;
  std::vector<double> r;
  std::vector<bool> bad(kRays, false);
  for (int it = 0; it < 2; ++it) {
    std::vector<double> rref;
    double R = ref_r;
    if (ref) {
      rref = polygon_radii(*ref, c);
      R = median(rref);
    }
    if (!(R > 1)) return out;
    double blood = 0;
    const std::vector<double> radii = ray_edges(s, c, R, blood);
    std::vector<bool> ok(kRays);
    int nok = 0;
    for (int i = 0; i < kRays; ++i) {
      ok[static_cast<std::size_t>(i)] = std::isfinite(radii[static_cast<std::size_t>(i)]);
      nok += ok[static_cast<std::size_t>(i)];
    }
    if (nok < kRays / 4) return out;
    r = fill_rays(radii, ok);
    if (ref) {
      std::vector<double> ratio;
      for (int i = 0; i < kRays; ++i)
        if (ok[static_cast<std::size_t>(i)])
          ratio.push_back(r[static_cast<std::size_t>(i)] / rref[static_cast<std::size_t>(i)]);
      const double sc = median(ratio);
      for (int i = 0; i < kRays; ++i) {
        const auto u = static_cast<std::size_t>(i);
        bad[u] = !ok[u] || r[u] > 1.2 * sc * rref[u] || r[u] < 0.5 * sc * rref[u];
        if (bad[u]) r[u] = sc * rref[u];
      }
    } else {
      const std::vector<double> loc = circ_filter(r, 6, vmed);
      std::vector<bool> keep(kRays);
      int nk = 0;
      for (int i = 0; i < kRays; ++i) {
        const auto u = static_cast<std::size_t>(i);
        bad[u] = !ok[u] || r[u] > 1.25 * loc[u];
        keep[u] = !bad[u];
        nk += keep[u];
      }
      if (nk < kRays / 4) return out;
      r = fill_rays(radii, keep);
    }
    // Robust ellipse: fitted to rays not beyond 1.2 x the median; rays beyond 1.15 x it are cut.
    const double rm = median(r);
    std::vector<cv::Point2f> pts;
    for (int i = 0; i < kRays; ++i)
      if (r[static_cast<std::size_t>(i)] <= 1.2 * rm)
        pts.emplace_back(
            static_cast<float>(c.x + r[static_cast<std::size_t>(i)] * std::cos(ray_angle(i))),
            static_cast<float>(c.y + r[static_cast<std::size_t>(i)] * std::sin(ray_angle(i))));
    if (pts.size() >= 8) {
      const cv::RotatedRect e = cv::fitEllipse(pts);
      for (int i = 0; i < kRays; ++i) {
        const auto u = static_cast<std::size_t>(i);
        const double er = ellipse_ray(e, c, std::cos(ray_angle(i)), std::sin(ray_angle(i)));
        if (std::isfinite(er) && er > 0 && r[u] > 1.15 * er) {
          r[u] = er;
          bad[u] = true;
        }
      }
    }
    r = circ_filter(r, 2, vmed);
    r = circ_filter(circ_filter(r, 4, vmax), 4, vmin);
    out.poly = rays_to_polygon(c, r);
    out.blood = blood;
    c = centroid(out.poly);
  }
  int nbad = 0;
  for (bool b : bad) nbad += b;
  out.replaced = nbad / static_cast<double>(kRays);
  out.area_mm2 = polygon_area(out.poly);
  out.ok = true;
  return out;
}

// The mean of the contours' centres (one contour per phase).
Pt mean_centre(const std::vector<RayContour>& cs) {
  Pt m;
  for (const auto& c : cs) {
    const Pt q = centroid(c.poly);
    m.x += q.x / static_cast<double>(cs.size());
    m.y += q.y / static_cast<double>(cs.size());
  }
  return m;
}

SliceImage smoothed(const Volume& v, int k) {
  SliceImage s;
  s.sx = v.geom.spacing[0];
  s.sy = v.geom.spacing[1];
  cv::GaussianBlur(slice_view(v, k), s.im, {0, 0}, 0.7);
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// [SECTION] propagation, temporal smoothing, basal rule, rasterising

nlohmann::ordered_json LvSegmentation::summary() const {
  nlohmann::ordered_json j;
  j["slices"] = slices;
  j["seed_slice"] = seed_slice;
  j["ed_phase_seed_slice"] = ed_phase;
  j["es_phase_seed_slice"] = es_phase;
  j["base_direction"] = base_direction;
  j["basal_rule"] = basal_rule;
  j["apical_rule"] = apical_rule;
  nlohmann::ordered_json areas = nlohmann::ordered_json::array();
  for (const auto& ph : area_mm2) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (double a : ph) row.push_back(std::round(a * 10) / 10);
    areas.push_back(row);
  }
  j["area_mm2"] = areas;  // [phase][slice]
  j["warnings"] = warnings;
  return j;
}

LvSegmentation segment_lv(const std::vector<const Volume*>& phases, const LvSeed& seed) {
  check_stack(phases);
  const auto& g = phases[0]->geom;
  const int P = static_cast<int>(phases.size());
  const int S = g.size[2], nx = g.size[0], ny = g.size[1];
  const double sx = g.spacing[0], sy = g.spacing[1];
  if (seed.slice < 0 || seed.slice >= S)
    throw std::invalid_argument("LV segmentation: seed slice " + std::to_string(seed.slice) +
                                " is outside the stack (0.." + std::to_string(S - 1) + ")");
  const int k0 = seed.slice;
  double ref_r = seed.radius_mm > 0 ? seed.radius_mm : 20.0;
  const Pt c0{seed.col * sx, seed.row * sy};

  std::vector<std::vector<RayContour>> res(static_cast<std::size_t>(S));  // [slice][phase]
  auto images = [&](int k) {
    std::vector<SliceImage> v;
    for (const Volume* p : phases) v.push_back(smoothed(*p, k));
    return v;
  };
  // The seed slice: a first pass from the seed, then again against its temporal median shape.
  {
    const auto im = images(k0);
    std::vector<RayContour> first;
    for (int p = 0; p < P; ++p) {
      first.push_back(ray_contour(im[static_cast<std::size_t>(p)], c0, nullptr, ref_r));
      if (!first.back().ok)
        throw std::runtime_error("LV segmentation: no cavity around the seed on slice " +
                                 std::to_string(k0) + " in phase " + std::to_string(p) +
                                 " (seed pixel " + fixed(seed.col, 1) + ", " + fixed(seed.row, 1) +
                                 "; " + volume_bounds_text(g) + ")");
    }
    const Pt cm = mean_centre(first);
    std::vector<std::vector<double>> rr;
    for (const auto& f : first) rr.push_back(polygon_radii(f.poly, cm));
    std::vector<double> med(kRays);
    for (int i = 0; i < kRays; ++i) {
      std::vector<double> col;
      for (const auto& r : rr) col.push_back(r[static_cast<std::size_t>(i)]);
      med[static_cast<std::size_t>(i)] = median(col);
    }
    const std::vector<Pt> refp = rays_to_polygon(cm, med);
    for (int p = 0; p < P; ++p) {
      RayContour rc = ray_contour(im[static_cast<std::size_t>(p)], cm, &refp, 0);
      if (!rc.ok) rc = first[static_cast<std::size_t>(p)];
      res[static_cast<std::size_t>(k0)].push_back(rc);
    }
  }
  std::string end_note[2];
  for (int dir : {-1, 1}) {
    const std::vector<RayContour>* prev = &res[static_cast<std::size_t>(k0)];
    int k = k0 + dir;
    for (; k >= 0 && k < S; k += dir) {
      const auto im = images(k);
      std::vector<RayContour> cur;
      bool failed = false;
      for (int p = 0; p < P && !failed; ++p) {
        const auto& pr = (*prev)[static_cast<std::size_t>(p)];
        cur.push_back(ray_contour(im[static_cast<std::size_t>(p)], centroid(pr.poly), &pr.poly, 0));
        failed = !cur.back().ok;
      }
      if (failed) {
        end_note[dir > 0] = "no cavity wall found on slice " + std::to_string(k);
        break;
      }
      std::vector<double> areas;
      double replaced = 0;
      for (const auto& c : cur) {
        areas.push_back(c.area_mm2);
        replaced += c.replaced / P;
      }
      if (median(areas) < 70) {
        end_note[dir > 0] = "the cavity on slice " + std::to_string(k) + " is below 0.7 cm²";
        break;
      }
      if (replaced > 0.5) {
        end_note[dir > 0] = "more than half the rays on slice " + std::to_string(k) +
                            " found no wall near the neighbouring slice's contour";
        break;
      }
      res[static_cast<std::size_t>(k)] = std::move(cur);
      prev = &res[static_cast<std::size_t>(k)];
    }
    if (end_note[dir > 0].empty())
      end_note[dir > 0] = "the stack ends (slice " + std::to_string(k - dir) + " is its last)";
  }
  // Temporal smoothing: each ray's radius is the median of three neighbouring phases.
  if (P >= 3) {
    for (int k = 0; k < S; ++k) {
      auto& sl = res[static_cast<std::size_t>(k)];
      if (sl.empty()) continue;
      const Pt cc = mean_centre(sl);
      std::vector<std::vector<double>> R;
      for (const auto& c : sl) R.push_back(polygon_radii(c.poly, cc));
      for (int p = 0; p < P; ++p) {
        std::vector<double> r(kRays);
        for (int i = 0; i < kRays; ++i)
          r[static_cast<std::size_t>(i)] =
              median({R[static_cast<std::size_t>((p + P - 1) % P)][static_cast<std::size_t>(i)],
                      R[static_cast<std::size_t>(p)][static_cast<std::size_t>(i)],
                      R[static_cast<std::size_t>((p + 1) % P)][static_cast<std::size_t>(i)]});
        sl[static_cast<std::size_t>(p)].poly = rays_to_polygon(cc, r);
        sl[static_cast<std::size_t>(p)].area_mm2 =
            polygon_area(sl[static_cast<std::size_t>(p)].poly);
      }
    }
  }
  LvSegmentation out;
  out.seed_slice = k0;
  const auto& seed_res = res[static_cast<std::size_t>(k0)];
  int ed = 0, es = 0;
  for (int p = 0; p < P; ++p) {
    if (seed_res[static_cast<std::size_t>(p)].area_mm2 >
        seed_res[static_cast<std::size_t>(ed)].area_mm2)
      ed = p;
    if (seed_res[static_cast<std::size_t>(p)].area_mm2 <
        seed_res[static_cast<std::size_t>(es)].area_mm2)
      es = p;
  }
  out.ed_phase = ed;
  out.es_phase = es;
  std::vector<int> found;
  for (int k = 0; k < S; ++k)
    if (!res[static_cast<std::size_t>(k)].empty()) found.push_back(k);
  auto contraction = [&](int k) {
    const auto& sl = res[static_cast<std::size_t>(k)];
    const double a_ed = sl[static_cast<std::size_t>(ed)].area_mm2;
    return a_ed > 0 ? 1 - sl[static_cast<std::size_t>(es)].area_mm2 / a_ed : 0.0;
  };
  // The base: the end whose two outermost slices are larger at ED.
  auto end_area = [&](int dir) {
    std::vector<int> ks;
    for (int k : found)
      if ((k - k0) * dir > 0) ks.push_back(k);
    std::sort(ks.begin(), ks.end(),
              [&](int a, int b) { return std::abs(a - k0) > std::abs(b - k0); });
    double s = 0;
    int n = 0;
    for (std::size_t i = 0; i < ks.size() && i < 2; ++i, ++n)
      s += res[static_cast<std::size_t>(ks[i])][static_cast<std::size_t>(ed)].area_mm2;
    return n ? s / n : 0.0;
  };
  const int base = end_area(1) >= end_area(-1) ? 1 : -1;
  out.base_direction = base;
  std::vector<bool> keep(static_cast<std::size_t>(S), false);
  for (int k : found) keep[static_cast<std::size_t>(k)] = true;
  out.apical_rule = end_note[base < 0];
  out.basal_rule = end_note[base > 0];
  if (P >= 2 && ed != es) {
    std::vector<double> cs;
    for (int k : found) cs.push_back(contraction(k));
    const double mid = median(cs);
    const double limit = std::max(0.05, 0.35 * mid);
    for (int k = k0 + base; k >= 0 && k < S && keep[static_cast<std::size_t>(k)]; k += base) {
      const double c = contraction(k);
      if (c < limit) {
        out.basal_rule = "slice " + std::to_string(k) + " contracts by " + fixed(100 * c, 1) +
                         " % from ED to ES, below " + fixed(100 * limit, 1) +
                         " % (0.35 x the median " + fixed(100 * mid, 1) +
                         " %): past the mitral valve plane, not ventricle";
        for (int q = k; q >= 0 && q < S; q += base) keep[static_cast<std::size_t>(q)] = false;
        break;
      }
    }
  } else {
    out.warnings.push_back(
        "a single phase (or no area change): the basal slice cannot be told from the atrium by "
        "its contraction; every slice with an enclosed cavity was kept");
  }
  for (int k = 0; k < S; ++k)
    if (keep[static_cast<std::size_t>(k)]) out.slices.push_back(k);

  // Labels, contours and areas.
  out.area_mm2.assign(static_cast<std::size_t>(P),
                      std::vector<double>(static_cast<std::size_t>(S), 0));
  const Vec3 normal = normalized(g.index_to_patient.transform_vector({0, 0, 1}));
  bool border = false;
  for (int p = 0; p < P; ++p) {
    LabelVolume lv;
    lv.geom = g;
    lv.cine = phases[static_cast<std::size_t>(p)]->cine;
    lv.labels.assign(g.voxel_count(), 0);
    ContourStack cst;
    cst.phase_index = lv.cine.phase_index;
    cst.phase_count = lv.cine.phase_count;
    cst.trigger_time_ms = lv.cine.trigger_time_ms;
    cst.nominal_interval_ms = lv.cine.nominal_interval_ms;
    for (int k : out.slices) {
      const std::vector<Pt> hull =
          convex_hull(res[static_cast<std::size_t>(k)][static_cast<std::size_t>(p)].poly);
      std::uint8_t* plane = lv.labels.data() + static_cast<std::size_t>(k) * nx * ny;
      rasterise(hull, sx, sy, nx, ny, plane, 1);
      int count = 0;
      for (int q = 0; q < nx * ny; ++q) count += plane[q] != 0;
      out.area_mm2[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)] = count * sx * sy;
      for (const Pt& h : hull)
        if (h.x < sx * 0.5 || h.y < sy * 0.5 || h.x > (nx - 1.5) * sx || h.y > (ny - 1.5) * sy)
          border = true;
      ContourSlice cs;
      cs.slice_index = k;
      cs.origin = g.to_patient({0, 0, static_cast<double>(k)});
      cs.normal = normal;
      Contour c;
      c.label = "lv_endo";
      // Dense samples: the hull resampled evenly along its perimeter (64 points).
      double per = 0;
      for (std::size_t i = 0; i < hull.size(); ++i)
        per += std::hypot(hull[(i + 1) % hull.size()].x - hull[i].x,
                          hull[(i + 1) % hull.size()].y - hull[i].y);
      std::vector<Vec3> samples;
      double acc = 0;
      std::size_t seg = 0;
      for (int q = 0; q < kRays && hull.size() >= 3; ++q) {
        const double target = per * q / kRays;
        while (seg < hull.size()) {
          const Pt& a = hull[seg];
          const Pt& b = hull[(seg + 1) % hull.size()];
          const double l = std::hypot(b.x - a.x, b.y - a.y);
          if (acc + l >= target || seg + 1 == hull.size()) {
            const double f = l > 0 ? std::clamp((target - acc) / l, 0.0, 1.0) : 0.0;
            samples.push_back(g.to_patient({(a.x + f * (b.x - a.x)) / sx,
                                            (a.y + f * (b.y - a.y)) / sy, static_cast<double>(k)}));
            break;
          }
          acc += l;
          ++seg;
        }
      }
      c.samples = samples;
      c.control_points = samples;
      c.note = "segmentation.LvCavity ray contour (convex hull)";
      cs.contours.push_back(std::move(c));
      cst.slices.push_back(std::move(cs));
    }
    out.labels.push_back(std::move(lv));
    out.contours.push_back(std::move(cst));
  }
  if (border) out.warnings.push_back("the LV cavity touches the image border on some slice");
  if (out.slices.size() < 2)
    out.warnings.push_back("the LV was found on only " + std::to_string(out.slices.size()) +
                           " slice(s)");
  return out;
}

// ---------------------------------------------------------------------------------------------
// [SECTION] the seed figure

Image2D draw_seed(const Volume& v, const LvSeed& seed, const LvSegmentation* seg, int phase) {
  const auto& g = v.geom;
  const int nx = g.size[0], ny = g.size[1];
  const int k = std::clamp(seed.slice, 0, g.size[2] - 1);
  cv::Mat sl = slice_view(v, k);
  std::vector<float> vals(sl.begin<float>(), sl.end<float>());
  const double hi = std::max(1e-6, percentile(vals, 99.5));
  // Square pixels for display: scale so the smaller spacing is one display pixel, then to >= 512.
  const double smin = std::min(g.spacing[0], g.spacing[1]);
  double zoom = std::max(1.0, 512.0 / std::max(nx * g.spacing[0] / smin, ny * g.spacing[1] / smin));
  const int W = static_cast<int>(std::lround(nx * g.spacing[0] / smin * zoom));
  const int H = static_cast<int>(std::lround(ny * g.spacing[1] / smin * zoom));
  cv::Mat gray8;
  cv::Mat(sl * (255.0 / hi)).convertTo(gray8, CV_8U);
  cv::Mat big;
  cv::resize(gray8, big, {W, H}, 0, 0, cv::INTER_LINEAR);
  cv::Mat rgb;
  cv::cvtColor(big, rgb, cv::COLOR_GRAY2RGB);
  const double fx = static_cast<double>(W) / nx, fy = static_cast<double>(H) / ny;
  auto to_px = [&](double col, double row) {
    return cv::Point(static_cast<int>(std::lround((col + 0.5) * fx)),
                     static_cast<int>(std::lround((row + 0.5) * fy)));
  };
  if (seg && phase >= 0 && phase < static_cast<int>(seg->contours.size())) {
    for (const auto& cs : seg->contours[static_cast<std::size_t>(phase)].slices) {
      if (cs.slice_index != k) continue;
      const Mat4 inv = inverse(g.index_to_patient);
      std::vector<cv::Point> pts;
      for (const auto& c : cs.contours)
        for (const Vec3& p : c.samples) {
          const Vec3 ijk = inv.transform_point(p);
          pts.push_back(to_px(ijk.x, ijk.y));
        }
      if (!pts.empty()) cv::polylines(rgb, pts, true, {60, 220, 60}, 2, cv::LINE_AA);
    }
  }
  const cv::Point c = to_px(seed.col, seed.row);
  cv::drawMarker(rgb, c, {255, 60, 60}, cv::MARKER_CROSS, 24, 2, cv::LINE_AA);
  if (seed.radius_mm > 0)
    cv::ellipse(rgb, c,
                {static_cast<int>(seed.radius_mm / g.spacing[0] * fx),
                 static_cast<int>(seed.radius_mm / g.spacing[1] * fy)},
                0, 0, 360, {255, 200, 40}, 1, cv::LINE_AA);
  std::ostringstream t;
  t << "LV seed (" << seed.method << "): slice " << k << ", pixel " << fixed(seed.col, 1) << ", "
    << fixed(seed.row, 1);
  cv::putText(rgb, t.str(), {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1,
              cv::LINE_AA);
  std::ostringstream t2;
  t2 << "(" << fixed(seed.patient_mm.x, 1) << ", " << fixed(seed.patient_mm.y, 1) << ", "
     << fixed(seed.patient_mm.z, 1) << ") mm LPS";
  cv::putText(rgb, t2.str(), {8, 40}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1,
              cv::LINE_AA);
  Image2D img;
  img.width = W;
  img.height = H;
  img.channels = 3;
  img.pixels.assign(rgb.data, rgb.data + static_cast<std::size_t>(W) * H * 3);
  return img;
}

}  // namespace cathflow::segmentation
