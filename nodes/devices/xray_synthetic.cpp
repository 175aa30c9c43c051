// nodes/devices/xray_synthetic.cpp — synthetic fluoroscopy: closed-form line integrals through
// the phantom's anatomy, a catheter wire, quantum noise (model in xray_synthetic.hpp).
#include "nodes/devices/xray_synthetic.hpp"

#include <tbb/blocked_range.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "core/sys/parallel.hpp"

namespace cathflow::devices {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Interval {
  double a = kInf, b = -kInf;
  bool empty() const { return !(a < b); }
  double length() const { return empty() ? 0.0 : b - a; }
};
Interval meet(const Interval& x, const Interval& y) {
  return {std::max(x.a, y.a), std::min(x.b, y.b)};
}

// Ray q0 + s·d against an axis-aligned ellipsoid.
Interval ellipsoid_interval(const phantom::Ellipsoid& e, const Vec3& q0, const Vec3& d) {
  const Vec3 o{(q0.x - e.centre.x) / e.semi_axes.x, (q0.y - e.centre.y) / e.semi_axes.y,
               (q0.z - e.centre.z) / e.semi_axes.z};
  const Vec3 k{d.x / e.semi_axes.x, d.y / e.semi_axes.y, d.z / e.semi_axes.z};
  const double a = dot(k, k), b = dot(o, k), c = dot(o, o) - 1;
  const double disc = b * b - a * c;
  if (a <= 0 || disc <= 0) return {};
  const double r = std::sqrt(disc);
  return {(-b - r) / a, (-b + r) / a};
}

// Ray against the half-space z <= zc.
Interval below_plane(double zc, const Vec3& q0, const Vec3& d) {
  if (d.z > 0) return {-kInf, (zc - q0.z) / d.z};
  if (d.z < 0) return {(zc - q0.z) / d.z, kInf};
  return q0.z <= zc ? Interval{-kInf, kInf} : Interval{};
}

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

Vec3 catmull_rom(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, double t) {
  const double t2 = t * t, t3 = t2 * t;
  return 0.5 * ((2 * p1) + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2 +
                (3 * p1 - p0 - 3 * p2 + p3) * t3);
}

void check_range(const char* name, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    std::ostringstream os;
    os << "XraySimConfig." << name << ": expected " << lo << " .. " << hi << ", found " << v;
    throw std::invalid_argument(os.str());
  }
}

}  // namespace

void XraySimConfig::validate() const {
  phantom.validate();
  check_range("mu_body_per_mm", mu_body_per_mm, 0, 1);
  check_range("blood_contrast_per_mm", blood_contrast_per_mm, -0.1, 1);
  check_range("myocardium_contrast_per_mm", myocardium_contrast_per_mm, -0.1, 1);
  check_range("photons_per_pixel", photons_per_pixel, 1, 1e9);
  check_range("window_min", window_min, -100, 100);
  check_range("window_max", window_max, -100, 100);
  if (!(window_max > window_min))
    throw std::invalid_argument("XraySimConfig.window_max: expected more than window_min (" +
                                std::to_string(window_min) + "), found " +
                                std::to_string(window_max));
  if (bits != 8 && bits != 16)
    throw std::invalid_argument("XraySimConfig.bits: expected 8 or 16, found " +
                                std::to_string(bits));
  check_range("catheter_radius_mm", catheter_radius_mm, 0.05, 10);
  check_range("catheter_mu_per_mm", catheter_mu_per_mm, 0, 100);
  check_range("tip_radius_mm", tip_radius_mm, 0, 20);
  check_range("tip_mu_per_mm", tip_mu_per_mm, 0, 100);
  check_range("catheter_period_s", catheter_period_s, 0.1, 1e6);
}

// ---------------------------------------------------------------------------------------------
// True cardiac clock

TrueCardiacClock::TrueCardiacClock(EcgSynConfig ecg, double start_s,
                                   std::vector<double> trigger_times_ms, double nominal_interval_ms)
    : syn_(ecg),
      start_s_(start_s),
      trig_(std::move(trigger_times_ms)),
      nominal_ms_(nominal_interval_ms) {
  if (trig_.empty()) throw std::invalid_argument("TrueCardiacClock: no trigger times");
  if (!std::is_sorted(trig_.begin(), trig_.end()))
    throw std::invalid_argument("TrueCardiacClock: trigger times are not ascending");
}

void TrueCardiacClock::ensure_beat_after(double m) {
  const auto chunk = static_cast<std::size_t>(std::max(1.0, 0.1 * syn_.config().sample_rate_hz));
  // At 20 bpm a beat takes 3 s: anything longer than a minute past m is a model failure.
  const double limit = m + 60.0;
  while (syn_.beats().empty() || syn_.beats().back().r_time_s <= m) {
    scratch_.clear();
    syn_.generate(chunk, scratch_);
    if (static_cast<double>(syn_.samples_generated()) / syn_.config().sample_rate_hz > limit)
      throw std::runtime_error(
          "TrueCardiacClock: no R-peak in the minute after t = " + std::to_string(m) + " s");
  }
}

TrueCardiacClock::State TrueCardiacClock::at(double t_s) {
  const double m = t_s - start_s_;
  ensure_beat_after(std::max(m, 0.0));
  const auto& b = syn_.beats();
  std::size_t k = 0;
  double r = 0, rr = 0;
  if (m < b.front().r_time_s) {
    ensure_beat_after(b.front().r_time_s);
    rr = b.size() > 1 ? b[1].r_time_s - b[0].r_time_s : 60.0 / syn_.config().heart_rate_bpm;
    r = b[0].r_time_s - rr;
  } else {
    auto it = std::upper_bound(b.begin(), b.end(), m,
                               [](double x, const SynBeat& s) { return x < s.r_time_s; });
    k = static_cast<std::size_t>(it - b.begin()) - 1;  // b[k] <= m < b[k + 1]
    r = b[k].r_time_s;
    rr = b[k + 1].r_time_s - r;
  }
  State s;
  const double d_ms = (m - r) * 1000.0;
  s.time_since_r_ms = d_ms;
  s.rr_s = rr;
  s.cycle_fraction = std::clamp((m - r) / rr, 0.0, 1.0);
  const double scaled = nominal_ms_ > 0 ? d_ms * nominal_ms_ / (rr * 1000.0) : d_ms;
  int idx = static_cast<int>(trig_.size()) - 1;
  for (std::size_t i = 0; i < trig_.size(); ++i)
    if (trig_[i] <= scaled) idx = static_cast<int>(i);
  s.phase = idx;
  return s;
}

std::vector<double> TrueCardiacClock::r_times() const {
  std::vector<double> r;
  for (const auto& b : syn_.beats()) r.push_back(start_s_ + b.r_time_s);
  return r;
}

// ---------------------------------------------------------------------------------------------
// Geometry

RayGeometry RayGeometry::of(const Projection& p) {
  Mat4 m = Mat4::identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = p.P[r * 4 + c];
  Mat4 mi;
  if (!invert(m, mi))
    throw std::invalid_argument("projection from '" + p.from +
                                "': the 3x3 part of P is singular (not a pinhole projection)");
  RayGeometry g;
  const Vec3 p4{p.P[3], p.P[7], p.P[11]};
  g.source = -mi.transform_vector(p4);
  g.du = mi.transform_vector({1, 0, 0});
  g.dv = mi.transform_vector({0, 1, 0});
  g.d0 = mi.transform_vector({0, 0, 1});
  g.mm_per_px = 0.5 * (norm(g.du) + norm(g.dv));
  return g;
}

XraySimulator::XraySimulator(XraySimConfig config)
    : cfg_((config.validate(), config)), heart_(cfg_.phantom) {
  to_heart_ = inverse(heart_.heart_to_patient());
  // The chest of phantom_model.cpp (HeartModel::in_body): an elliptic cylinder along patient z
  // around a point right-posterior of the heart; the tests check this copy against in_body().
  const Vec3 c = heart_.heart_to_patient().transform_point({0, 0, 30}) + Vec3{-35, 45, 0};
  body_cx_ = c.x;
  body_cy_ = c.y;
  double a = kInf, b = kInf, cz = kInf, base = kInf;
  for (int i = 0; i < heart_.phase_count(); ++i) {
    const auto& s = heart_.shape(i);
    a = std::min(a, s.lv_blood.semi_axes.x);
    b = std::min(b, s.lv_blood.semi_axes.y);
    cz = std::min(cz, s.lv_blood.centre.z);
    base = std::min(base, s.base_z);
  }
  tip_a_ = 0.45 * a;
  tip_b_ = 0.45 * b;
  tip_c_ = cz;
  base_ed_ = base;
}

Vec3 XraySimulator::tip_at(double t_s) const {
  const double phi = 2 * 3.14159265358979323846 * t_s / cfg_.catheter_period_s;
  const Vec3 q{tip_a_ * std::cos(phi), tip_b_ * std::sin(phi),
               tip_c_ * (0.8 + 0.2 * std::sin(2 * phi))};
  return heart_.to_patient(q);
}

std::vector<Vec3> XraySimulator::wire_at(double t_s) const {
  const Vec3 tip = to_heart_.transform_point(tip_at(t_s));
  // Control points in the heart frame: the tip, the LV outflow at the base, then up and away
  // (the ascending aorta) until well outside the heart.
  const Vec3 base{0, 0, base_ed_};
  const std::vector<Vec3> ctl{tip + (tip - base) * 0.2,
                              tip,
                              (tip + base) * 0.5,
                              base,
                              Vec3{0, 0, base_ed_ + 40},
                              Vec3{-15, 20, base_ed_ + 90},
                              Vec3{-30, 40, base_ed_ + 220},
                              Vec3{-40, 55, base_ed_ + 340}};
  std::vector<Vec3> out;
  for (std::size_t i = 1; i + 2 < ctl.size(); ++i) {
    const int n = std::max(1, static_cast<int>(std::ceil(norm(ctl[i + 1] - ctl[i]))));
    for (int j = 0; j < n; ++j)
      out.push_back(heart_.to_patient(
          catmull_rom(ctl[i - 1], ctl[i], ctl[i + 1], ctl[i + 2], static_cast<double>(j) / n)));
  }
  out.push_back(heart_.to_patient(ctl[ctl.size() - 2]));
  return out;
}

std::array<double, 5> XraySimulator::chords_mm(const RayGeometry& g, int phase, double u,
                                               double v) const {
  const Vec3 d = g.du * u + g.dv * v + g.d0;
  const double dn = norm(d);
  const Interval front{0, kInf};
  // Body: elliptic cylinder in patient x, y.
  const double ox = (g.source.x - body_cx_) / body_ax_, oy = (g.source.y - body_cy_) / body_ay_;
  const double dx = d.x / body_ax_, dy = d.y / body_ay_;
  const double qa = dx * dx + dy * dy, qb = ox * dx + oy * dy, qc = ox * ox + oy * oy - 1;
  Interval body;
  if (qa > 0 && qb * qb - qa * qc > 0) {
    const double r = std::sqrt(qb * qb - qa * qc);
    body = {(-qb - r) / qa, (-qb + r) / qa};
  }
  body = meet(body, front);
  // Heart.
  const auto& s = heart_.shape(phase);
  const Vec3 q0 = to_heart_.transform_point(g.source);
  const Vec3 dq = to_heart_.transform_vector(d);
  const Interval h = meet(below_plane(s.base_z, q0, dq), front);
  const Interval lvo = meet(ellipsoid_interval(s.lv_outer, q0, dq), h);
  const Interval lvb = meet(ellipsoid_interval(s.lv_blood, q0, dq), lvo);
  const Interval rvo = meet(ellipsoid_interval(s.rv_outer, q0, dq), h);
  const Interval rvb = meet(ellipsoid_interval(s.rv_blood, q0, dq), rvo);
  const double l_lvb = lvb.length();
  const double l_lvw = lvo.length() - l_lvb;
  const double l_rvb = rvb.length() - meet(rvb, lvo).length();
  const double l_rvw = rvo.length() - meet(rvo, lvo).length() - l_rvb;
  return {body.length() * dn, l_lvb * dn, std::max(0.0, l_lvw) * dn, std::max(0.0, l_rvb) * dn,
          std::max(0.0, l_rvw) * dn};
}

namespace {
// Attenuation of the catheter at pixels near its projection, accumulated into `acc` (row-major,
// width x height): wire chords (min distance over segments) plus the tip sphere.
// The catheter's attenuation over the bounding box of its projection (the rest is zero).
struct CatheterMap {
  int x0 = 0, y0 = 0, w = 0, h = 0;
  std::vector<float> a;
  float at(int x, int y) const {
    x -= x0, y -= y0;
    return (x >= 0 && y >= 0 && x < w && y < h) ? a[static_cast<std::size_t>(y) * w + x] : 0.f;
  }
};

// Wire chords (nearest axis distance over all segments) plus the tip sphere.
CatheterMap draw_catheter(const XraySimConfig& c, const Projection& p, const RayGeometry& g,
                          const std::vector<Vec3>& wire, const Vec3& tip) {
  struct Seg {
    std::array<double, 2> a, b;
    double k0, k1;
    int xa, xb, ya, yb;
  };
  std::vector<Seg> segs;
  CatheterMap m;
  int x_lo = p.width, x_hi = -1, y_lo = p.height, y_hi = -1;
  for (std::size_t i = 0; i + 1 < wire.size(); ++i) {
    double w0 = 0, w1 = 0;
    Seg s;
    s.a = p.project(wire[i], &w0);
    s.b = p.project(wire[i + 1], &w1);
    if (w0 <= 0 || w1 <= 0) continue;                  // behind the source
    s.k0 = w0 * g.mm_per_px, s.k1 = w1 * g.mm_per_px;  // mm per pixel at each end
    const double reach = c.catheter_radius_mm / std::min(s.k0, s.k1) + 1;
    s.xa = std::max(0, static_cast<int>(std::floor(std::min(s.a[0], s.b[0]) - reach)));
    s.xb = std::min(p.width - 1, static_cast<int>(std::ceil(std::max(s.a[0], s.b[0]) + reach)));
    s.ya = std::max(0, static_cast<int>(std::floor(std::min(s.a[1], s.b[1]) - reach)));
    s.yb = std::min(p.height - 1, static_cast<int>(std::ceil(std::max(s.a[1], s.b[1]) + reach)));
    if (s.xa > s.xb || s.ya > s.yb) continue;
    x_lo = std::min(x_lo, s.xa), x_hi = std::max(x_hi, s.xb), y_lo = std::min(y_lo, s.ya),
    y_hi = std::max(y_hi, s.yb);
    segs.push_back(s);
  }
  double wt = 0;
  const auto tp = p.project(tip, &wt);
  const double kt = wt * g.mm_per_px;
  const bool tip_on = c.tip_radius_mm > 0 && wt > 0;
  int tx0 = 0, tx1 = -1, ty0 = 0, ty1 = -1;
  if (tip_on) {
    const double reach = c.tip_radius_mm / kt + 1;
    tx0 = std::max(0, static_cast<int>(std::floor(tp[0] - reach)));
    tx1 = std::min(p.width - 1, static_cast<int>(std::ceil(tp[0] + reach)));
    ty0 = std::max(0, static_cast<int>(std::floor(tp[1] - reach)));
    ty1 = std::min(p.height - 1, static_cast<int>(std::ceil(tp[1] + reach)));
    if (tx0 <= tx1 && ty0 <= ty1)
      x_lo = std::min(x_lo, tx0), x_hi = std::max(x_hi, tx1), y_lo = std::min(y_lo, ty0),
      y_hi = std::max(y_hi, ty1);
  }
  if (x_lo > x_hi || y_lo > y_hi) return m;
  m.x0 = x_lo, m.y0 = y_lo, m.w = x_hi - x_lo + 1, m.h = y_hi - y_lo + 1;
  const std::size_t n = static_cast<std::size_t>(m.w) * m.h;
  std::vector<float> rho(n, std::numeric_limits<float>::infinity());
  for (const Seg& s : segs) {
    const double ex = s.b[0] - s.a[0], ey = s.b[1] - s.a[1], l2 = ex * ex + ey * ey;
    for (int y = s.ya; y <= s.yb; ++y)
      for (int x = s.xa; x <= s.xb; ++x) {
        double t = l2 > 0 ? ((x - s.a[0]) * ex + (y - s.a[1]) * ey) / l2 : 0;
        t = std::clamp(t, 0.0, 1.0);
        const double px = s.a[0] + t * ex - x, py = s.a[1] + t * ey - y;
        const double r_mm = std::sqrt(px * px + py * py) * (s.k0 + t * (s.k1 - s.k0));
        float& slot = rho[static_cast<std::size_t>(y - m.y0) * m.w + (x - m.x0)];
        slot = std::min(slot, static_cast<float>(r_mm));
      }
  }
  m.a.assign(n, 0.f);
  const double r2 = c.catheter_radius_mm * c.catheter_radius_mm;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = rho[i];
    if (r < c.catheter_radius_mm)
      m.a[i] = static_cast<float>(c.catheter_mu_per_mm * 2 * std::sqrt(r2 - r * r));
  }
  if (!tip_on) return m;
  const double rt2 = c.tip_radius_mm * c.tip_radius_mm;
  for (int y = ty0; y <= ty1; ++y)
    for (int x = tx0; x <= tx1; ++x) {
      const double dx = (x - tp[0]) * kt, dy = (y - tp[1]) * kt, r2t = dx * dx + dy * dy;
      if (r2t < rt2)
        m.a[static_cast<std::size_t>(y - m.y0) * m.w + (x - m.x0)] +=
            static_cast<float>(c.tip_mu_per_mm * 2 * std::sqrt(rt2 - r2t));
    }
  return m;
}
}  // namespace

double XraySimulator::line_integral(const Projection& p, int phase, double u, double v, double t_s,
                                    bool with_catheter) const {
  const RayGeometry g = RayGeometry::of(p);
  const auto l = chords_mm(g, phase, u, v);
  double a = cfg_.mu_body_per_mm * l[0] + cfg_.blood_contrast_per_mm * (l[1] + l[3]) +
             cfg_.myocardium_contrast_per_mm * (l[2] + l[4]);
  if (with_catheter && cfg_.catheter) {
    const int x = static_cast<int>(std::lround(u)), y = static_cast<int>(std::lround(v));
    if (x >= 0 && y >= 0 && x < p.width && y < p.height)
      a += draw_catheter(cfg_, p, g, wire_at(t_s), tip_at(t_s)).at(x, y);
  }
  return a;
}

namespace {
// xoshiro256** (Blackman & Vigna): fast, good-quality 64-bit generator for the per-row noise.
struct Xoshiro {
  std::uint64_t s[4];
  explicit Xoshiro(std::uint64_t seed) {
    for (auto& v : s) v = seed = splitmix(seed);
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next() {
    const std::uint64_t r = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0], s[3] ^= s[1], s[1] ^= s[2], s[0] ^= s[3], s[2] ^= t, s[3] = rotl(s[3], 45);
    return r;
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};
// Standard normal deviates in pairs (Box–Muller).
// Single precision: the deviates scale a noise term of a few per cent, far above float rounding.
struct Normal {
  Xoshiro& g;
  float spare = 0;
  bool has = false;
  float operator()() {
    if (has) {
      has = false;
      return spare;
    }
    const std::uint64_t b = g.next();
    // Two 24-bit uniforms from one draw; u1 in (0, 1].
    const float u1 = (static_cast<float>(b >> 40) + 1.0f) * 0x1.0p-24f;
    const float u2 = static_cast<float>((b >> 16) & 0xFFFFFF) * 0x1.0p-24f;
    const float r = std::sqrt(-2.0f * std::log(u1)), a = 6.28318530717958647692f * u2;
    spare = r * std::sin(a);
    has = true;
    return r * std::cos(a);
  }
};
// Poisson deviate for small means (Knuth's multiplication method; lambda <= 64).
long poisson_small(double lambda, Xoshiro& g) {
  const double limit = std::exp(-lambda);
  long k = 0;
  double prod = g.uniform();
  while (prod > limit) {
    ++k;
    prod *= g.uniform();
  }
  return k;
}
bool same_projection(const Projection& a, const Projection& b) {
  return a.P == b.P && a.width == b.width && a.height == b.height && a.from == b.from;
}
}  // namespace

std::shared_ptr<const std::vector<float>> XraySimulator::anatomy_map(const Projection& p,
                                                                     int phase) const {
  {
    std::lock_guard lock(cache_mutex_);
    if (!cached_for_ || !same_projection(*cached_for_, p)) {
      cache_.assign(static_cast<std::size_t>(heart_.phase_count()), nullptr);
      cached_for_ = p;
    }
    if (cache_[phase]) return cache_[phase];
  }
  const RayGeometry g = RayGeometry::of(p);
  const int w = p.width, h = p.height;
  auto map = std::make_shared<std::vector<float>>(static_cast<std::size_t>(w) * h);
  // Pixels whose rays may meet the heart: the projected bounding box of its outer surfaces.
  const auto& s = heart_.shape(phase);
  int hx0 = 0, hx1 = w - 1, hy0 = 0, hy1 = h - 1;
  {
    Vec3 lo{kInf, kInf, kInf}, hi{-kInf, -kInf, -kInf};
    for (const auto* e : {&s.lv_outer, &s.rv_outer})
      for (int i = 0; i < 3; ++i) {
        lo[i] = std::min(lo[i], e->centre[i] - e->semi_axes[i]);
        hi[i] = std::max(hi[i], e->centre[i] + e->semi_axes[i]);
      }
    hi.z = std::min(hi.z, s.base_z);
    double u0 = kInf, u1 = -kInf, v0 = kInf, v1 = -kInf;
    bool behind = false;
    for (int c = 0; c < 8; ++c) {
      const Vec3 q{(c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z};
      double wd = 0;
      const auto uv = p.project(heart_.to_patient(q), &wd);
      if (wd <= 0) behind = true;
      u0 = std::min(u0, uv[0]), u1 = std::max(u1, uv[0]), v0 = std::min(v0, uv[1]),
      v1 = std::max(v1, uv[1]);
    }
    if (!behind) {
      hx0 = static_cast<int>(std::clamp(std::floor(u0) - 1, -1.0, static_cast<double>(w)));
      hx1 = static_cast<int>(std::clamp(std::ceil(u1) + 1, -1.0, static_cast<double>(w)));
      hy0 = static_cast<int>(std::clamp(std::floor(v0) - 1, -1.0, static_cast<double>(h)));
      hy1 = static_cast<int>(std::clamp(std::ceil(v1) + 1, -1.0, static_cast<double>(h)));
    }
  }
  cathflow::sys::parallel_for(
      tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y != rows.end(); ++y) {
          const bool heart_row = y >= hy0 && y <= hy1;
          float* out = map->data() + static_cast<std::size_t>(y) * w;
          for (int x = 0; x < w; ++x) {
            double a;
            if (heart_row && x >= hx0 && x <= hx1) {
              const auto l = chords_mm(g, phase, x, y);
              a = cfg_.mu_body_per_mm * l[0] + cfg_.blood_contrast_per_mm * (l[1] + l[3]) +
                  cfg_.myocardium_contrast_per_mm * (l[2] + l[4]);
            } else {
              // Body only: the heart terms vanish outside its box.
              const Vec3 d = g.du * x + g.dv * y + g.d0;
              const double ox = (g.source.x - body_cx_) / body_ax_,
                           oy = (g.source.y - body_cy_) / body_ay_;
              const double dx = d.x / body_ax_, dy = d.y / body_ay_;
              const double qa = dx * dx + dy * dy, qb = ox * dx + oy * dy,
                           qc = ox * ox + oy * oy - 1, disc = qb * qb - qa * qc;
              double len = 0;
              if (qa > 0 && disc > 0) {
                const double r = std::sqrt(disc);
                len = std::max(0.0, (-qb + r) / qa) - std::max(0.0, (-qb - r) / qa);
              }
              a = cfg_.mu_body_per_mm * std::max(0.0, len) * norm(d);
            }
            out[x] = static_cast<float>(a);
          }
        }
      });
  std::lock_guard lock(cache_mutex_);
  const std::size_t bytes = map->size() * sizeof(float);
  std::size_t held = 0;
  for (const auto& m : cache_) held += m ? m->size() * sizeof(float) : 0;
  if (cached_for_ && same_projection(*cached_for_, p) && held + bytes <= kCacheBytes)
    cache_[phase] = map;
  return map;
}

XrayFrame XraySimulator::render(const Projection& p, int phase, double t_s,
                                std::uint64_t frame_index, XrayTruth* truth) const {
  if (p.width <= 0 || p.height <= 0 || p.width > 16384 || p.height > 16384)
    throw std::invalid_argument("projection from '" + p.from + "': detector size " +
                                std::to_string(p.width) + " x " + std::to_string(p.height) +
                                " px, expected 1 .. 16384 on each side");
  if (phase < 0 || phase >= heart_.phase_count())
    throw std::invalid_argument("phase " + std::to_string(phase) + " outside 0 .. " +
                                std::to_string(heart_.phase_count() - 1));
  const RayGeometry g = RayGeometry::of(p);  // checks the projection before anything else
  const int w = p.width, h = p.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  const auto anatomy = anatomy_map(p, phase);
  CatheterMap cath;
  const Vec3 tip = tip_at(t_s);
  if (cfg_.catheter) cath = draw_catheter(cfg_, p, g, wire_at(t_s), tip);

  XrayFrame f;
  f.width = w;
  f.height = h;
  f.bits = cfg_.bits;
  f.pixels.resize(n);
  const double maxv = cfg_.bits == 8 ? 255.0 : 65535.0;
  const double scale = maxv / (cfg_.window_max - cfg_.window_min);
  const double n0 = cfg_.photons_per_pixel, log_n0 = std::log(n0);
  const std::uint64_t frame_seed = splitmix(cfg_.noise_seed ^ splitmix(frame_index + 1));
  cathflow::sys::parallel_for(
      tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y != rows.end(); ++y) {
          Xoshiro rng(frame_seed + static_cast<std::uint64_t>(y));
          Normal normal{rng};
          const std::size_t row = static_cast<std::size_t>(y) * w;
          const bool cath_row = y >= cath.y0 && y < cath.y0 + cath.h;
          for (int x = 0; x < w; ++x) {
            const std::size_t i = row + x;
            const double a = (*anatomy)[i] + (cath_row ? cath.at(x, y) : 0.f);
            double measured = a;
            if (cfg_.noise) {
              // Photon count N ~ Poisson(lambda), Gaussian with the same mean and variance
              // above 64.
              const float lambda = static_cast<float>(n0) * std::exp(-static_cast<float>(a));
              const float count = lambda > 64 ? lambda + std::sqrt(lambda) * normal()
                                              : static_cast<float>(poisson_small(lambda, rng));
              measured = log_n0 - std::log(std::max(count, 0.5f));
            }
            const double val = std::clamp((measured - cfg_.window_min) * scale, 0.0, maxv);
            f.pixels[i] = static_cast<std::uint16_t>(val + 0.5);
          }
        }
      });
  if (truth) {
    truth->tip = tip;
    double wd = 0;
    truth->tip_px = p.project(tip, &wd);
    truth->tip_depth = wd;
    truth->tip_in_image = wd > 0 && truth->tip_px[0] >= -0.5 && truth->tip_px[1] >= -0.5 &&
                          truth->tip_px[0] < w - 0.5 && truth->tip_px[1] < h - 0.5;
  }
  return f;
}

}  // namespace cathflow::devices
