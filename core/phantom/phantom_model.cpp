// cathflow/core/phantom/phantom_model.cpp — the analytic beating-heart model (see the header).
#include "core/phantom/phantom_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace cathflow::phantom {

using ojson = nlohmann::ordered_json;

namespace {

constexpr double kPi = std::numbers::pi;

// Model constants (end diastole = cycle fraction 0).
constexpr double kEdvMl = 130.0;          // LV end-diastolic volume
constexpr double kEsvMl = 55.0;           // LV end-systolic volume (EF 57.7 %)
constexpr double kEsFraction = 0.35;      // end systole at 35 % of the RR interval
constexpr double kMyocardiumMl = 120.0;   // LV myocardial volume (constant)
constexpr double kLongSemiAxisEd = 48.0;  // c at ED (mm)
constexpr double kBaseEd = 68.0;          // base plane height above the apex at ED (mm)
constexpr double kLongShortening = 0.10;  // relative shortening of c at ES
constexpr double kBaseDescent = 0.17;     // relative descent of the base at ES
constexpr double kAspectBA = 0.92;        // b / a of the LV cross-section
constexpr double kRvWall = 3.0;           // RV free wall thickness (mm)

std::string num(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

ojson vec_json(const Vec3& v) {
  return ojson::array({v.x, v.y, v.z});
}

Vec3 vec_from(const ojson& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number())
    throw std::invalid_argument("phantom truth: " + where +
                                ": expected an array of 3 numbers, found " + j.dump());
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

const ojson& field(const ojson& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    throw std::invalid_argument("phantom truth: " + where + ": missing field '" + key + "'");
  return j.at(key);
}

double num_field(const ojson& j, const char* key, const std::string& where) {
  const ojson& v = field(j, key, where);
  if (!v.is_number())
    throw std::invalid_argument("phantom truth: " + where + "." + key +
                                ": expected a number, found " + v.dump());
  return v.get<double>();
}

ojson ellipsoid_json(const Ellipsoid& e) {
  return ojson{{"centre", vec_json(e.centre)}, {"semi_axes", vec_json(e.semi_axes)}};
}

Ellipsoid ellipsoid_from(const ojson& j, const std::string& where) {
  Ellipsoid e;
  e.centre = vec_from(field(j, "centre", where), where + ".centre");
  e.semi_axes = vec_from(field(j, "semi_axes", where), where + ".semi_axes");
  if (!(e.semi_axes.x > 0 && e.semi_axes.y > 0 && e.semi_axes.z > 0))
    throw std::invalid_argument("phantom truth: " + where + ".semi_axes: expected positive values");
  return e;
}

// Smooth raised-cosine step from 0 (at s = 0) to 1 (at s = 1), zero slope at both ends.
double ramp(double s) {
  return 0.5 * (1.0 - std::cos(kPi * std::clamp(s, 0.0, 1.0)));
}

// ---- Eberly's robust point-to-ellipse / ellipsoid distance (first quadrant / octant) ----------

double robust_length2(double a, double b) {
  const double m = std::max(std::abs(a), std::abs(b));
  if (m == 0) return 0;
  const double x = a / m, y = b / m;
  return m * std::sqrt(x * x + y * y);
}
double robust_length3(double a, double b, double c) {
  const double m = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (m == 0) return 0;
  const double x = a / m, y = b / m, z = c / m;
  return m * std::sqrt(x * x + y * y + z * z);
}

double root2(double r0, double z0, double z1, double g) {
  const double n0 = r0 * z0;
  double s0 = z1 - 1, s1 = (g < 0 ? 0 : robust_length2(n0, z1) - 1), s = 0;
  for (int i = 0; i < 2200; ++i) {
    s = 0.5 * (s0 + s1);
    if (s == s0 || s == s1) break;
    const double ra = n0 / (s + r0), rb = z1 / (s + 1);
    g = ra * ra + rb * rb - 1;
    if (g > 0)
      s0 = s;
    else if (g < 0)
      s1 = s;
    else
      break;
  }
  return s;
}

// e0 >= e1 > 0, y0, y1 >= 0.
double ellipse_first_quadrant(double e0, double e1, double y0, double y1, double& x0, double& x1) {
  if (y1 > 0) {
    if (y0 > 0) {
      const double z0 = y0 / e0, z1 = y1 / e1, g = z0 * z0 + z1 * z1 - 1;
      if (g != 0) {
        const double r0 = (e0 / e1) * (e0 / e1), sbar = root2(r0, z0, z1, g);
        x0 = r0 * y0 / (sbar + r0);
        x1 = y1 / (sbar + 1);
        return std::hypot(x0 - y0, x1 - y1);
      }
      x0 = y0;
      x1 = y1;
      return 0;
    }
    x0 = 0;
    x1 = e1;
    return std::abs(y1 - e1);
  }
  const double numer0 = e0 * y0, denom0 = e0 * e0 - e1 * e1;
  if (numer0 < denom0) {
    const double xde0 = numer0 / denom0;
    x0 = e0 * xde0;
    x1 = e1 * std::sqrt(std::max(0.0, 1 - xde0 * xde0));
    return std::hypot(x0 - y0, x1);
  }
  x0 = e0;
  x1 = 0;
  return std::abs(y0 - e0);
}

double root3(double r0, double r1, double z0, double z1, double z2, double g) {
  const double n0 = r0 * z0, n1 = r1 * z1;
  double s0 = z2 - 1, s1 = (g < 0 ? 0 : robust_length3(n0, n1, z2) - 1), s = 0;
  for (int i = 0; i < 2200; ++i) {
    s = 0.5 * (s0 + s1);
    if (s == s0 || s == s1) break;
    const double ra = n0 / (s + r0), rb = n1 / (s + r1), rc = z2 / (s + 1);
    g = ra * ra + rb * rb + rc * rc - 1;
    if (g > 0)
      s0 = s;
    else if (g < 0)
      s1 = s;
    else
      break;
  }
  return s;
}

// e0 >= e1 >= e2 > 0, y >= 0 componentwise.
double ellipsoid_first_octant(const double e[3], const double y[3], double x[3]) {
  if (y[2] > 0) {
    if (y[1] > 0) {
      if (y[0] > 0) {
        const double z0 = y[0] / e[0], z1 = y[1] / e[1], z2 = y[2] / e[2];
        const double g = z0 * z0 + z1 * z1 + z2 * z2 - 1;
        if (g != 0) {
          const double r0 = (e[0] / e[2]) * (e[0] / e[2]), r1 = (e[1] / e[2]) * (e[1] / e[2]);
          const double sbar = root3(r0, r1, z0, z1, z2, g);
          x[0] = r0 * y[0] / (sbar + r0);
          x[1] = r1 * y[1] / (sbar + r1);
          x[2] = y[2] / (sbar + 1);
          return robust_length3(x[0] - y[0], x[1] - y[1], x[2] - y[2]);
        }
        x[0] = y[0];
        x[1] = y[1];
        x[2] = y[2];
        return 0;
      }
      x[0] = 0;
      return ellipse_first_quadrant(e[1], e[2], y[1], y[2], x[1], x[2]);
    }
    if (y[0] > 0) {
      x[1] = 0;
      return ellipse_first_quadrant(e[0], e[2], y[0], y[2], x[0], x[2]);
    }
    x[0] = 0;
    x[1] = 0;
    x[2] = e[2];
    return std::abs(y[2] - e[2]);
  }
  const double denom0 = e[0] * e[0] - e[2] * e[2], denom1 = e[1] * e[1] - e[2] * e[2];
  const double numer0 = e[0] * y[0], numer1 = e[1] * y[1];
  if (numer0 < denom0 && numer1 < denom1) {
    const double xde0 = numer0 / denom0, xde1 = numer1 / denom1;
    const double discr = 1 - xde0 * xde0 - xde1 * xde1;
    if (discr > 0) {
      x[0] = e[0] * xde0;
      x[1] = e[1] * xde1;
      x[2] = e[2] * std::sqrt(discr);
      return robust_length3(x[0] - y[0], x[1] - y[1], x[2]);
    }
  }
  x[2] = 0;
  return ellipse_first_quadrant(e[0], e[1], y[0], y[1], x[0], x[1]);
}

// ---- RV volume: cross-section areas in closed form --------------------------------------------

// Integral over [x1, x2] of b * sqrt(1 - ((x - x0) / a)^2) dx (half an elliptic strip).
double half_ellipse_integral(double x0, double a, double b, double x1, double x2) {
  auto G = [](double u) {
    u = std::clamp(u, -1.0, 1.0);
    return 0.5 * (u * std::sqrt(std::max(0.0, 1 - u * u)) + std::asin(u));
  };
  return a * b * (G((x2 - x0) / a) - G((x1 - x0) / a));
}

struct Section {  // cross-section ellipse centred (x0, 0) with semi-axes a (x), b (y); empty if a
                  // <= 0
  double x0 = 0, a = 0, b = 0;
  double half_height(double x) const {
    if (a <= 0) return 0;
    const double u = (x - x0) / a;
    return u >= 1 || u <= -1 ? 0 : b * std::sqrt(1 - u * u);
  }
};

Section section_at(const Ellipsoid& e, double z) {
  const double w = (z - e.centre.z) / e.semi_axes.z;
  if (w <= -1 || w >= 1) return {};
  const double f = std::sqrt(1 - w * w);
  return {e.centre.x, e.semi_axes.x * f, e.semi_axes.y * f};
}

// Area of {inside r} minus {inside r and inside l}: both centred on the x axis.
double crescent_area(const Section& r, const Section& l) {
  if (r.a <= 0) return 0;
  const double full = kPi * r.a * r.b;
  if (l.a <= 0) return full;
  const double lo = std::max(r.x0 - r.a, l.x0 - l.a), hi = std::min(r.x0 + r.a, l.x0 + l.a);
  if (hi <= lo) return full;
  std::vector<double> cuts{lo, hi};
  // roots of r.half^2 == l.half^2
  const double A = l.b * l.b / (l.a * l.a) - r.b * r.b / (r.a * r.a);
  const double B = 2 * r.b * r.b * r.x0 / (r.a * r.a) - 2 * l.b * l.b * l.x0 / (l.a * l.a);
  const double C =
      r.b * r.b * (1 - r.x0 * r.x0 / (r.a * r.a)) - l.b * l.b * (1 - l.x0 * l.x0 / (l.a * l.a));
  if (std::abs(A) > 1e-14) {
    const double d = B * B - 4 * A * C;
    if (d >= 0) {
      const double sq = std::sqrt(d);
      cuts.push_back((-B + sq) / (2 * A));
      cuts.push_back((-B - sq) / (2 * A));
    }
  } else if (std::abs(B) > 1e-14) {
    cuts.push_back(-C / B);
  }
  std::sort(cuts.begin(), cuts.end());
  double inter = 0;
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double x1 = std::max(cuts[i], lo), x2 = std::min(cuts[i + 1], hi);
    if (x2 <= x1) continue;
    const double xm = 0.5 * (x1 + x2);
    const bool r_smaller = r.half_height(xm) <= l.half_height(xm);
    inter += r_smaller ? half_ellipse_integral(r.x0, r.a, r.b, x1, x2)
                       : half_ellipse_integral(l.x0, l.a, l.b, x1, x2);
  }
  return full - 2 * inter;
}

double rv_volume_mm3(const PhaseShape& s) {
  const Ellipsoid& rv = s.rv_blood;
  const double z0 = rv.centre.z - rv.semi_axes.z;
  const double z1 = std::min(s.base_z, rv.centre.z + rv.semi_axes.z);
  if (z1 <= z0) return 0;
  std::vector<double> breaks{z0, z1};
  const double lz0 = s.lv_outer.centre.z - s.lv_outer.semi_axes.z;
  const double lz1 = s.lv_outer.centre.z + s.lv_outer.semi_axes.z;
  for (double z : {lz0, lz1})
    if (z > z0 && z < z1) breaks.push_back(z);
  std::sort(breaks.begin(), breaks.end());
  // 8-point Gauss–Legendre on 256 panels per smooth segment.
  static const double gx[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                               -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                               0.7966664774136267,  0.9602898564975363};
  static const double gw[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                               0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                               0.2223810344533745, 0.1012285362903763};
  double v = 0;
  for (std::size_t b = 0; b + 1 < breaks.size(); ++b) {
    const int panels = 256;
    const double h = (breaks[b + 1] - breaks[b]) / panels;
    for (int p = 0; p < panels; ++p) {
      const double m = breaks[b] + (p + 0.5) * h;
      for (int g = 0; g < 8; ++g) {
        const double z = m + 0.5 * h * gx[g];
        v += 0.5 * h * gw[g] * crescent_area(section_at(rv, z), section_at(s.lv_outer, z));
      }
    }
  }
  return v;
}

Vec3 normalized_or_throw(const Vec3& v) {
  const double n = norm(v);
  if (!(n > 0)) throw std::logic_error("phantom: degenerate axis");
  return v / n;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void PhantomOptions::validate() const {
  auto bad = [](const std::string& f, const std::string& want, const std::string& got) {
    throw std::invalid_argument("phantom option '" + f + "': expected " + want + ", found " + got);
  };
  if (phases < 1 || phases > 200) bad("phases", "1..200", std::to_string(phases));
  if (slices < 1 || slices > 1024) bad("slices", "1..1024", std::to_string(slices));
  if (matrix < 16 || matrix > 1024) bad("matrix", "16..1024", std::to_string(matrix));
  for (int i = 0; i < 3; ++i)
    if (!(spacing[i] >= 0.1 && spacing[i] <= 50))
      bad("spacing", "three values in 0.1..50 mm",
          num(spacing.x) + "," + num(spacing.y) + "," + num(spacing.z));
  if (contrast != "enhanced" && contrast != "unenhanced")
    bad("contrast", "'enhanced' or 'unenhanced'", "'" + contrast + "'");
  if (!(snr > 0) || !std::isfinite(snr)) bad("snr", "a positive number", num(snr));
  if (!(heart_rate_bpm >= 20 && heart_rate_bpm <= 250))
    bad("heart_rate_bpm", "20..250", num(heart_rate_bpm));
}

ojson PhantomOptions::to_json() const {
  return ojson{{"phases", phases},
               {"slices", slices},
               {"matrix", matrix},
               {"spacing", vec_json(spacing)},
               {"oblique", oblique},
               {"contrast", contrast},
               {"snr", snr},
               {"seed", seed},
               {"heart_rate_bpm", heart_rate_bpm}};
}

PhantomOptions PhantomOptions::from_json(const ojson& j) {
  const std::string w = "options";
  PhantomOptions o;
  o.phases = static_cast<int>(num_field(j, "phases", w));
  o.slices = static_cast<int>(num_field(j, "slices", w));
  o.matrix = static_cast<int>(num_field(j, "matrix", w));
  o.spacing = vec_from(field(j, "spacing", w), w + ".spacing");
  const ojson& ob = field(j, "oblique", w);
  if (!ob.is_boolean())
    throw std::invalid_argument("phantom truth: options.oblique: expected a boolean");
  o.oblique = ob.get<bool>();
  const ojson& c = field(j, "contrast", w);
  if (!c.is_string())
    throw std::invalid_argument("phantom truth: options.contrast: expected a string");
  o.contrast = c.get<std::string>();
  o.snr = num_field(j, "snr", w);
  const ojson& s = field(j, "seed", w);
  if (!s.is_number_unsigned() && !s.is_number_integer())
    throw std::invalid_argument("phantom truth: options.seed: expected an integer");
  o.seed = s.get<std::uint64_t>();
  o.heart_rate_bpm = num_field(j, "heart_rate_bpm", w);
  o.validate();
  return o;
}

double Ellipsoid::level(const Vec3& q) const {
  const double x = (q.x - centre.x) / semi_axes.x, y = (q.y - centre.y) / semi_axes.y,
               z = (q.z - centre.z) / semi_axes.z;
  return x * x + y * y + z * z;
}

double truncated_ellipsoid_volume_mm3(const Ellipsoid& e, double zcut) {
  const double c = e.semi_axes.z;
  const double h = std::clamp(zcut - e.centre.z, -c, c);  // cut height relative to the centre
  // pi a b * integral_{-c}^{h} (1 - z^2/c^2) dz
  return kPi * e.semi_axes.x * e.semi_axes.y * ((h + c) - (h * h * h + c * c * c) / (3 * c * c));
}

double closest_point_on_ellipse(double e0, double e1, double y0, double y1, double& x0,
                                double& x1) {
  const bool swap = e1 > e0;
  double a = swap ? e1 : e0, b = swap ? e0 : e1;
  double p0 = std::abs(swap ? y1 : y0), p1 = std::abs(swap ? y0 : y1);
  double q0 = 0, q1 = 0;
  const double d = ellipse_first_quadrant(a, b, p0, p1, q0, q1);
  if (swap) std::swap(q0, q1);
  x0 = std::copysign(q0, y0);
  x1 = std::copysign(q1, y1);
  return d;
}

double closest_point_on_ellipsoid(const Vec3& semi_axes, const Vec3& y, Vec3& closest) {
  int perm[3] = {0, 1, 2};  // perm[k] = original axis of sorted axis k (descending)
  std::sort(perm, perm + 3, [&](int i, int j) { return semi_axes[i] > semi_axes[j]; });
  double e[3], yy[3], xx[3];
  for (int k = 0; k < 3; ++k) {
    e[k] = semi_axes[perm[k]];
    yy[k] = std::abs(y[perm[k]]);
  }
  const double d = ellipsoid_first_octant(e, yy, xx);
  for (int k = 0; k < 3; ++k) closest[perm[k]] = std::copysign(xx[k], y[perm[k]]);
  return d;
}

// ---------------------------------------------------------------------------------------------

double HeartModel::lv_volume_curve_ml(double t) {
  t = t - std::floor(t);
  const double dv = kEdvMl - kEsvMl;
  if (t <= kEsFraction) return kEsvMl + dv * (1 - ramp(t / kEsFraction));       // ejection
  if (t <= 0.55) return kEsvMl + dv * 0.70 * ramp((t - kEsFraction) / 0.20);    // rapid filling
  if (t <= 0.80) return kEsvMl + dv * (0.70 + 0.10 * ramp((t - 0.55) / 0.25));  // diastasis
  return kEsvMl + dv * (0.80 + 0.20 * ramp((t - 0.80) / 0.20));                 // atrial kick
}

HeartModel::HeartModel(PhantomOptions o) : opt_(std::move(o)) {
  opt_.validate();
  build_geometry();
  const double rr = nominal_interval_ms();
  for (int p = 0; p < opt_.phases; ++p) {
    PhaseShape s;
    s.index = p;
    s.cycle_fraction = static_cast<double>(p) / opt_.phases;
    s.trigger_time_ms = rr * s.cycle_fraction;
    const double v = lv_volume_curve_ml(s.cycle_fraction);
    const double f = (kEdvMl - v) / (kEdvMl - kEsvMl);  // contraction 0 (ED) .. 1 (ES)
    const double c = kLongSemiAxisEd * (1 - kLongShortening * f);
    s.base_z = kBaseEd * (1 - kBaseDescent * f);
    // Radial semi-axes from the exact truncated-ellipsoid volume: V = pi a b g(c, h).
    const double h = s.base_z - c;
    const double g = (h + c) - (h * h * h + c * c * c) / (3 * c * c);
    const double a = std::sqrt(v * 1000.0 / (kPi * kAspectBA * g));
    s.lv_blood = Ellipsoid{{0, 0, c}, {a, kAspectBA * a, c}};
    s.lv_volume_ml = truncated_ellipsoid_volume_mm3(s.lv_blood, s.base_z) / 1000.0;
    // Wall thickness t so that the myocardium keeps its volume (bisection, monotone in t).
    const double target = (v + kMyocardiumMl) * 1000.0;
    double lo = 0, hi = 60;
    for (int it = 0; it < 200; ++it) {
      const double t = 0.5 * (lo + hi);
      const Ellipsoid outer{{0, 0, c}, {a + t, kAspectBA * a + t, c + t}};
      (truncated_ellipsoid_volume_mm3(outer, s.base_z) < target ? lo : hi) = t;
    }
    const double t = 0.5 * (lo + hi);
    s.lv_outer = Ellipsoid{{0, 0, c}, {a + t, kAspectBA * a + t, c + t}};
    s.lv_myocardium_ml =
        truncated_ellipsoid_volume_mm3(s.lv_outer, s.base_z) / 1000.0 - s.lv_volume_ml;
    // RV: an ellipsoid hugging the septum on the +x side; shortens and narrows in systole.
    const double ar = 40.0 * (1 - 0.32 * f), br = 58.0 * (1 - 0.10 * f);
    const double cr = (c - 4.0);
    const double xr = s.lv_outer.semi_axes.x * 0.45;
    s.rv_blood = Ellipsoid{{xr, 0, c + 6.0}, {ar, br, cr}};
    s.rv_outer = Ellipsoid{s.rv_blood.centre, {ar + kRvWall, br + kRvWall, cr + kRvWall}};
    s.rv_volume_ml = rv_volume_mm3(s) / 1000.0;
    phases_.push_back(s);
  }
}

void HeartModel::build_geometry() {
  // Heart frame axes in patient LPS: e_z from apex to base, e_x towards the RV.
  Vec3 ez, ex_hint;
  if (opt_.oblique) {
    ez = normalized_or_throw({-0.62, 0.42, 0.66});  // base is right, posterior, superior of apex
    ex_hint = {-0.55, -0.83, 0.0};                  // RV anterior and to the right
  } else {
    ez = {0, 0, 1};
    ex_hint = {-0.6, -0.8, 0.0};
  }
  const Vec3 ex = normalized_or_throw(ex_hint - ez * dot(ex_hint, ez));
  const Vec3 ey = cross(ez, ex);
  const Vec3 apex{28.0, -46.0, -62.0};  // patient position of the LV endocardial apex
  heart_to_patient_ = Mat4::from_axes(ex, ey, ez, apex);
  patient_to_heart_ = inverse(heart_to_patient_);

  // Image axes: normal = long axis; rows follow patient x projected into the plane.
  const Vec3 n = ez;
  Vec3 row{1, 0, 0};
  if (opt_.oblique) row = normalized_or_throw(row - n * dot(row, n));
  const Vec3 col = cross(n, row);
  const Vec3 centre_heart{12.0, 0.0, 29.0};  // FOV centre: between LV and RV, mid long axis
  const Vec3 centre = heart_to_patient_.transform_point(centre_heart);
  const int nx = opt_.matrix, ny = opt_.matrix, nz = opt_.slices;
  const Vec3 origin = centre - row * (0.5 * (nx - 1) * opt_.spacing.x) -
                      col * (0.5 * (ny - 1) * opt_.spacing.y) -
                      n * (0.5 * (nz - 1) * opt_.spacing.z);
  geom_.size = {nx, ny, nz};
  geom_.spacing = {opt_.spacing.x, opt_.spacing.y, opt_.spacing.z};
  geom_.index_to_patient =
      Mat4::from_axes(row * opt_.spacing.x, col * opt_.spacing.y, n * opt_.spacing.z, origin);
}

const PhaseShape& HeartModel::at(int phase) const {
  if (phase < 0 || phase >= phase_count())
    throw std::out_of_range("phantom: phase " + std::to_string(phase) + " out of range 0.." +
                            std::to_string(phase_count() - 1));
  return phases_[static_cast<std::size_t>(phase)];
}

const PhaseShape& HeartModel::shape(int phase) const {
  return at(phase);
}
double HeartModel::trigger_time_ms(int phase) const {
  return at(phase).trigger_time_ms;
}
double HeartModel::lv_volume_ml(int phase) const {
  return at(phase).lv_volume_ml;
}
double HeartModel::rv_volume_ml(int phase) const {
  return at(phase).rv_volume_ml;
}
double HeartModel::lv_myocardium_volume_ml(int phase) const {
  return at(phase).lv_myocardium_ml;
}

Vec3 HeartModel::to_heart(const Vec3& p) const {
  return patient_to_heart_.transform_point(p);
}
Vec3 HeartModel::to_patient(const Vec3& q) const {
  return heart_to_patient_.transform_point(q);
}

bool HeartModel::in_body(const Vec3& p) const {
  // The chest: an elliptic cylinder along patient z around a point right-posterior of the heart.
  const Vec3 c = heart_to_patient_.transform_point({0, 0, 30}) + Vec3{-35, 45, 0};
  const double x = (p.x - c.x) / 165.0, y = (p.y - c.y) / 120.0;
  return x * x + y * y <= 1;
}

Tissue HeartModel::tissue(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  if (q.z <= s.base_z) {
    if (s.lv_outer.level(q) <= 1)
      return s.lv_blood.level(q) <= 1 ? Tissue::LvBlood : Tissue::LvWall;
    if (s.rv_outer.level(q) <= 1)
      return s.rv_blood.level(q) <= 1 ? Tissue::RvBlood : Tissue::RvWall;
  }
  return in_body(p) ? Tissue::Body : Tissue::Air;
}

bool HeartModel::in_lv_blood(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.lv_blood.level(q) <= 1;
}

bool HeartModel::in_lv_wall(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.lv_outer.level(q) <= 1 && s.lv_blood.level(q) > 1;
}

bool HeartModel::in_rv_blood(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.rv_blood.level(q) <= 1 && s.lv_outer.level(q) > 1;
}

bool HeartModel::in_rv_wall(int phase, const Vec3& p) const {
  return tissue(phase, p) == Tissue::RvWall;
}

Vec3 HeartModel::lv_blood_closest_point(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Ellipsoid& e = s.lv_blood;
  const Vec3 q = to_heart(p) - e.centre;    // relative to the ellipsoid centre
  const double zc = s.base_z - e.centre.z;  // cut height relative to the centre
  double best = std::numeric_limits<double>::infinity();
  Vec3 best_pt;
  // 1. The ellipsoid's global closest point, when it lies on the kept patch (z <= zc).
  Vec3 x;
  const double d_e = closest_point_on_ellipsoid(e.semi_axes, q, x);
  if (x.z <= zc) {
    best = d_e;
    best_pt = x;
  }
  // 2. The rim (ellipse where the plane cuts the ellipsoid) and 3. the flat cap inside it. When
  // the global closest point is cut away, the patch minimum lies on the rim or the cap is closer
  // (the segment to any patch point crosses the cap), so these candidates complete the search.
  const double w = zc / e.semi_axes.z;
  const double f = std::sqrt(std::max(0.0, 1 - w * w));
  const double ra = e.semi_axes.x * f, rb = e.semi_axes.y * f;
  if (ra > 0 && rb > 0) {
    double x0 = 0, x1 = 0;
    const double d2 = closest_point_on_ellipse(ra, rb, q.x, q.y, x0, x1);
    const double inside = (q.x / ra) * (q.x / ra) + (q.y / rb) * (q.y / rb);
    const double dz = q.z - zc;
    if (inside <= 1) {  // cap point straight below/above
      const double d = std::abs(dz);
      if (d < best) {
        best = d;
        best_pt = {q.x, q.y, zc};
      }
    } else {
      const double d = std::hypot(d2, dz);
      if (d < best) {
        best = d;
        best_pt = {x0, x1, zc};
      }
    }
  }
  return to_patient(best_pt + e.centre);
}

double HeartModel::lv_blood_surface_distance(int phase, const Vec3& p) const {
  return norm(lv_blood_closest_point(phase, p) - p);
}

double HeartModel::lv_blood_signed_distance(int phase, const Vec3& p) const {
  const double d = lv_blood_surface_distance(phase, p);
  return in_lv_blood(phase, p) ? -d : d;
}

// ---------------------------------------------------------------------------------------------

ojson HeartModel::truth() const {
  ojson j;
  j["format"] = "cathflow-phantom-truth";
  j["version"] = 1;
  j["options"] = opt_.to_json();
  j["units"] = "mm, ml, ms; patient coordinates are DICOM LPS";
  j["size"] = ojson::array({geom_.size[0], geom_.size[1], geom_.size[2]});
  j["spacing"] = ojson::array({geom_.spacing[0], geom_.spacing[1], geom_.spacing[2]});
  j["index_to_patient"] = ojson(geom_.index_to_patient.m);
  j["heart_to_patient"] = ojson(heart_to_patient_.m);
  j["nominal_interval_ms"] = nominal_interval_ms();
  j["model"] =
      "heart frame: origin at the LV endocardial apex, +z the long axis towards the base. LV blood "
      "= lv_blood ellipsoid with z <= base_z; LV myocardium = lv_outer ellipsoid with z <= base_z "
      "minus LV blood; RV blood = rv_blood ellipsoid with z <= base_z minus lv_outer; RV wall = "
      "rv_outer minus rv_blood minus lv_outer, z <= base_z";
  ojson ph = ojson::array();
  for (const PhaseShape& s : phases_) {
    ph.push_back(ojson{{"index", s.index},
                       {"cycle_fraction", s.cycle_fraction},
                       {"trigger_time_ms", s.trigger_time_ms},
                       {"lv_volume_ml", s.lv_volume_ml},
                       {"rv_volume_ml", s.rv_volume_ml},
                       {"lv_myocardium_ml", s.lv_myocardium_ml},
                       {"shape",
                        {{"base_z", s.base_z},
                         {"lv_blood", ellipsoid_json(s.lv_blood)},
                         {"lv_outer", ellipsoid_json(s.lv_outer)},
                         {"rv_blood", ellipsoid_json(s.rv_blood)},
                         {"rv_outer", ellipsoid_json(s.rv_outer)}}}});
  }
  j["phases"] = ph;
  return j;
}

HeartModel HeartModel::from_truth(const ojson& t) {
  if (!t.is_object() || t.value("format", "") != "cathflow-phantom-truth")
    throw std::invalid_argument("phantom truth: expected format 'cathflow-phantom-truth'");
  const ojson& ver = field(t, "version", "truth");
  if (!ver.is_number_integer() || ver.get<int>() != 1)
    throw std::invalid_argument("phantom truth: version: expected 1, found " + ver.dump());
  HeartModel m;
  m.opt_ = PhantomOptions::from_json(field(t, "options", "truth"));
  auto mat = [&](const char* key) {
    const ojson& a = field(t, key, "truth");
    if (!a.is_array() || a.size() != 16)
      throw std::invalid_argument(std::string("phantom truth: ") + key +
                                  ": expected 16 numbers (row-major 4x4)");
    Mat4 r;
    for (int i = 0; i < 16; ++i) {
      if (!a[i].is_number())
        throw std::invalid_argument(std::string("phantom truth: ") + key + ": element " +
                                    std::to_string(i) + " is not a number");
      r.m[i] = a[i].get<double>();
    }
    return r;
  };
  m.heart_to_patient_ = mat("heart_to_patient");
  m.patient_to_heart_ = inverse(m.heart_to_patient_);
  m.geom_.index_to_patient = mat("index_to_patient");
  m.geom_.size = {m.opt_.matrix, m.opt_.matrix, m.opt_.slices};
  m.geom_.spacing = {m.opt_.spacing.x, m.opt_.spacing.y, m.opt_.spacing.z};
  const ojson& ph = field(t, "phases", "truth");
  if (!ph.is_array() || ph.empty())
    throw std::invalid_argument("phantom truth: phases: expected a non-empty array");
  for (std::size_t i = 0; i < ph.size(); ++i) {
    const std::string w = "phases[" + std::to_string(i) + "]";
    PhaseShape s;
    s.index = static_cast<int>(num_field(ph[i], "index", w));
    s.cycle_fraction = num_field(ph[i], "cycle_fraction", w);
    s.trigger_time_ms = num_field(ph[i], "trigger_time_ms", w);
    const ojson& sh = field(ph[i], "shape", w);
    s.base_z = num_field(sh, "base_z", w + ".shape");
    s.lv_blood = ellipsoid_from(field(sh, "lv_blood", w), w + ".shape.lv_blood");
    s.lv_outer = ellipsoid_from(field(sh, "lv_outer", w), w + ".shape.lv_outer");
    s.rv_blood = ellipsoid_from(field(sh, "rv_blood", w), w + ".shape.rv_blood");
    s.rv_outer = ellipsoid_from(field(sh, "rv_outer", w), w + ".shape.rv_outer");
    // Volumes are recomputed from the shapes (the stored ones are informative).
    s.lv_volume_ml = truncated_ellipsoid_volume_mm3(s.lv_blood, s.base_z) / 1000.0;
    s.lv_myocardium_ml =
        truncated_ellipsoid_volume_mm3(s.lv_outer, s.base_z) / 1000.0 - s.lv_volume_ml;
    s.rv_volume_ml = rv_volume_mm3(s) / 1000.0;
    m.phases_.push_back(s);
  }
  return m;
}

}  // namespace cathflow::phantom
