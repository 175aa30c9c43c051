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
  if (realism != "simple" && realism != "patient")
    bad("realism", "'simple' or 'patient'", "'" + realism + "'");
  if (!(coil_shading >= 0 && coil_shading <= 0.9)) bad("coil_shading", "0..0.9", num(coil_shading));
  if (!(flow_voids >= 0 && flow_voids <= 1)) bad("flow_voids", "0..1", num(flow_voids));
  if (!(slice_shift_mm >= 0 && slice_shift_mm <= 20))
    bad("slice_shift_mm", "0..20 mm", num(slice_shift_mm));
  if (!(hrv >= 0 && hrv <= 0.1)) bad("hrv", "0..0.1 (relative SD of the RR interval)", num(hrv));
}

PhantomOptions PhantomOptions::preset(const std::string& realism) {
  PhantomOptions o;
  o.apply_preset(realism);
  return o;
}

void PhantomOptions::apply_preset(const std::string& r) {
  if (r != "simple" && r != "patient")
    throw std::invalid_argument(
        "phantom option 'realism': expected 'simple' or 'patient', found '" + r + "'");
  const bool on = r == "patient";
  realism = r;
  outflow_tract = left_atrium = rv_wrap = papillary = extra_structure = thorax = on;
  coil_shading = on ? 0.3 : 0.0;
  flow_voids = on ? 0.7 : 0.0;
  slice_shift_mm = on ? 4.0 : 0.0;
  hrv = on ? 0.04 : 0.0;
  partial_volume = true;
}

bool PhantomOptions::is_simple() const {
  return !outflow_tract && !left_atrium && !rv_wrap && !papillary && !extra_structure && !thorax &&
         coil_shading == 0 && flow_voids == 0 && slice_shift_mm == 0 && hrv == 0 && partial_volume;
}

ojson PhantomOptions::to_json() const {
  ojson j{{"phases", phases},
          {"slices", slices},
          {"matrix", matrix},
          {"spacing", vec_json(spacing)},
          {"oblique", oblique},
          {"contrast", contrast},
          {"snr", snr},
          {"seed", seed},
          {"heart_rate_bpm", heart_rate_bpm}};
  // The realism fields are written only when the phantom is not the simple one, so the simple
  // phantom's truth.json and DICOM UIDs (derived from this JSON) stay exactly as they were.
  if (realism != "simple" || !is_simple()) {
    j["realism"] = realism;
    j["outflow_tract"] = outflow_tract;
    j["left_atrium"] = left_atrium;
    j["rv_wrap"] = rv_wrap;
    j["papillary"] = papillary;
    j["extra_structure"] = extra_structure;
    j["thorax"] = thorax;
    j["coil_shading"] = coil_shading;
    j["flow_voids"] = flow_voids;
    j["slice_shift_mm"] = slice_shift_mm;
    j["hrv"] = hrv;
    j["partial_volume"] = partial_volume;
  }
  return j;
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
  // Realism fields are optional (absent = simple).
  if (j.contains("realism")) {
    if (!j["realism"].is_string())
      throw std::invalid_argument("phantom truth: options.realism: expected a string");
    o.realism = j["realism"].get<std::string>();
  }
  auto flag = [&](const char* key, bool& v) {
    if (!j.contains(key)) return;
    if (!j[key].is_boolean())
      throw std::invalid_argument(std::string("phantom truth: options.") + key +
                                  ": expected a boolean");
    v = j[key].get<bool>();
  };
  auto real = [&](const char* key, double& v) {
    if (j.contains(key)) v = num_field(j, key, w);
  };
  flag("outflow_tract", o.outflow_tract);
  flag("left_atrium", o.left_atrium);
  flag("rv_wrap", o.rv_wrap);
  flag("papillary", o.papillary);
  flag("extra_structure", o.extra_structure);
  flag("thorax", o.thorax);
  real("coil_shading", o.coil_shading);
  real("flow_voids", o.flow_voids);
  real("slice_shift_mm", o.slice_shift_mm);
  real("hrv", o.hrv);
  flag("partial_volume", o.partial_volume);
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
    PhaseShape s = make_shape(static_cast<double>(p) / opt_.phases);
    s.index = p;
    s.trigger_time_ms = rr * s.cycle_fraction;
    s.rv_volume_ml = rv_volume_mm3(s) / 1000.0;
    phases_.push_back(s);
  }
  if (!opt_.is_simple()) build_realism();
}

PhaseShape HeartModel::make_shape(double cycle_fraction) const {
  PhaseShape s;
  s.cycle_fraction = cycle_fraction;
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
  s.contraction = f;
  s.lv_wall_mm = t;
  if (!opt_.is_simple()) add_realism(s);
  return s;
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
  // FOV centre: between LV and RV, mid long axis. The patient preset plans its stack as a real
  // one is planned: from just beyond the apex to the atrium above the base.
  const Vec3 centre_heart{12.0, 0.0, opt_.realism == "patient" ? 35.0 : 29.0};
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
  if (!opt_.is_simple()) return tissue_at(s, q, p);
  if (q.z <= s.base_z) {
    if (s.lv_outer.level(q) <= 1)
      return s.lv_blood.level(q) <= 1 ? Tissue::LvBlood : Tissue::LvWall;
    if (s.rv_outer.level(q) <= 1)
      return s.rv_blood.level(q) <= 1 ? Tissue::RvBlood : Tissue::RvWall;
  }
  return in_body(p) ? Tissue::Body : Tissue::Air;
}

bool HeartModel::in_lv_blood(int phase, const Vec3& p) const {
  if (!opt_.is_simple()) return in_lv_cavity(phase, p) && !in_papillary(phase, p);
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.lv_blood.level(q) <= 1;
}

bool HeartModel::in_lv_wall(int phase, const Vec3& p) const {
  if (!opt_.is_simple()) return tissue(phase, p) == Tissue::LvWall;
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.lv_outer.level(q) <= 1 && s.lv_blood.level(q) > 1;
}

bool HeartModel::in_rv_blood(int phase, const Vec3& p) const {
  if (!opt_.is_simple()) return tissue(phase, p) == Tissue::RvBlood;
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

// ---- Realism (issue 31): anatomy and per-slice acquisition of the "patient" phantom ----------

namespace {

// Anatomy constants of the patient phantom (heart frame, mm).
constexpr double kAoRadius = 9.5;      // aortic annulus / root lumen radius
constexpr double kAoWall = 2.0;        // aortic wall thickness
constexpr double kAoLeaflet = 1.5;     // closed aortic valve thickness (along the axis)
constexpr double kAoTop = 55.0;        // the root ends this far along the axis
constexpr double kMitralValve = 2.0;   // mitral valve plane thickness above base_z
constexpr double kLaWall = 2.0;        // LA wall thickness
constexpr double kSeptumBase = 2.2;    // septal thickness reached at the base plane (rv_wrap)
constexpr double kSeptumStart = 0.45;  // septal thinning starts at this fraction of base_z
const Vec3 kStomachCentre{-27.0, 38.0, -16.0};  // left of and below the apex
const Vec3 kStomachSemi{30.0, 24.0, 21.0};

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Deterministic uniform numbers in [0, 1) from (seed, stream, index): portable across libraries.
double uniform01(std::uint64_t seed, std::uint64_t stream, std::uint64_t i) {
  return static_cast<double>(mix64(mix64(seed * 0x100000001B3ull + stream) + i) >> 11) * 0x1.0p-53;
}
double normal01(std::uint64_t seed, std::uint64_t stream, std::uint64_t i) {
  const double u1 = std::max(uniform01(seed, stream, 2 * i), 1e-300);
  const double u2 = uniform01(seed, stream, 2 * i + 1);
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
}

double dist_to_segment(const Vec3& q, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double t = std::clamp(dot(q - a, ab) / dot(ab, ab), 0.0, 1.0);
  return norm(q - (a + ab * t));
}

// Septal thickness at height z (rv_wrap): the LV wall thickness t up to kSeptumStart * base, then
// thinning smoothly to kSeptumBase at the base plane. `facing` (0..1) is how squarely the point
// faces the RV (cos of its angle from +x, 0 on the free-wall half): only the septum thins.
double septum_at(const PhaseShape& s, double z, double facing = 1.0) {
  const double z0 = kSeptumStart * s.base_z;
  if (z <= z0 || facing <= 0) return s.lv_wall_mm;
  return s.lv_wall_mm +
         (s.septum_base_mm - s.lv_wall_mm) * ramp((z - z0) / (s.base_z - z0)) * facing;
}

bool papillary_at(const PhaseShape& s, const Vec3& q) {
  for (const auto& c : s.papillary)
    if (dist_to_segment(q, c.a, c.b) <= c.r) return true;
  if (s.trabecula_depth_mm > 0 && q.z < 0.7 * s.base_z) {
    const Ellipsoid& e = s.lv_blood;
    const double w = (q.z - e.centre.z) / e.semi_axes.z, f2 = 1 - w * w;
    if (f2 <= 0) return false;
    const double f = std::sqrt(f2), ra = e.semi_axes.x * f, rb = e.semi_axes.y * f;
    const double u = q.x / ra, v = q.y / rb, rho = std::sqrt(u * u + v * v);
    const double depth = (1 - rho) * 0.5 * (ra + rb);
    if (depth < 0 || depth >= s.trabecula_depth_mm) return false;
    const double th = std::atan2(v, u);
    if (std::cos(th) > 0.3) return false;  // the septal side is smooth
    const double pattern = std::sin(9 * th + 0.21 * q.z) + std::sin(5 * th - 0.13 * q.z + 1.3);
    return pattern > 0.7 + 0.6 * depth / s.trabecula_depth_mm;  // strands taper inwards
  }
  return false;
}

// Area of the part x <= delta of the unit disc.
double unit_disc_segment(double delta) {
  if (delta >= 1) return kPi;
  if (delta <= -1) return 0;
  return kPi - std::acos(delta) + delta * std::sqrt(1 - delta * delta);
}

// Point of the LV blood-pool section at angle th, relative radius rho, height z.
Vec3 lv_section_point(const Ellipsoid& e, double th, double rho, double z) {
  const double w = (z - e.centre.z) / e.semi_axes.z, f = std::sqrt(std::max(0.0, 1 - w * w));
  return {rho * e.semi_axes.x * f * std::cos(th), rho * e.semi_axes.y * f * std::sin(th), z};
}

}  // namespace

void HeartModel::add_realism(PhaseShape& s) const {
  const double f = s.contraction, frac = s.cycle_fraction;
  if (opt_.outflow_tract) {
    s.ao_dir = normalized(Vec3{0.45, -0.15, 0.88});
    s.ao_radius = kAoRadius;
    s.ao_base = {7.0, -1.0, s.base_z};
    const double cos_t = s.ao_dir.z, sin_t = std::sqrt(1 - cos_t * cos_t);
    // The valve plane lies 2.5 mm above the base plane at its lowest rim point, so the two planes
    // never meet inside the tube (which keeps the LVOT volume pi r^2 ao_valve_s exact).
    s.ao_valve_s = (kAoRadius * sin_t + 2.5) / cos_t;
    s.ao_top_s = kAoTop;
    s.aortic_valve_open = frac > 0.03 && frac < kEsFraction - 0.02;  // ejection
    s.lvot_volume_ml = kPi * kAoRadius * kAoRadius * s.ao_valve_s / 1000.0;
    s.lv_volume_ml += s.lvot_volume_ml;
    if (opt_.flow_voids > 0 && frac > 0 && frac < kEsFraction) {
      const double e = std::sin(kPi * frac / kEsFraction);
      s.flow_void = opt_.flow_voids * e * e;
    }
  }
  if (opt_.left_atrium) {
    const double grow = 1 + 0.10 * f;  // the atrium fills while the ventricle ejects
    s.la_blood = Ellipsoid{{-8.0, -6.0, s.base_z + 12.0}, Vec3{30.0, 27.0, 26.0} * grow};
    s.la_outer =
        Ellipsoid{s.la_blood.centre, s.la_blood.semi_axes + Vec3{kLaWall, kLaWall, kLaWall}};
    s.has_la = true;
  }
  if (opt_.rv_wrap) s.septum_base_mm = kSeptumBase;
  if (opt_.papillary) {
    const double r = 4.0 * (1 + 0.3 * f);  // thicker in systole
    for (double deg : {140.0, 235.0}) {
      const double th = deg * kPi / 180;
      s.papillary.push_back({lv_section_point(s.lv_blood, th, 1.05, 0.28 * s.base_z),
                             lv_section_point(s.lv_blood, th, 0.55, 0.60 * s.base_z), r});
    }
    s.trabecula_depth_mm = 2.5 + 1.5 * f;
  }
}

void HeartModel::build_realism() {
  const int ns = opt_.slices, np = opt_.phases;
  const double rr = nominal_interval_ms();
  slice_shift_.assign(ns, {0.0, 0.0});
  slice_rr_.assign(ns, rr);
  for (int k = 0; k < ns; ++k) {
    if (opt_.slice_shift_mm > 0)
      for (int c = 0; c < 2; ++c)
        slice_shift_[k][c] =
            opt_.slice_shift_mm * (2 * uniform01(opt_.seed, 0x5111F7, 2 * k + c) - 1);
    if (opt_.hrv > 0)
      slice_rr_[k] = rr * (1 + opt_.hrv * std::clamp(normal01(opt_.seed, 0x4A7E, k), -2.5, 2.5));
  }
  if (opt_.hrv > 0) {
    // Retrospective gating divides each breath-hold's own RR interval into `phases` trigger
    // times. Systole lasts as long in every beat; diastole takes up the difference.
    const double ts = kEsFraction * rr;
    slice_shapes_.resize(static_cast<std::size_t>(np) * ns);
    for (int p = 0; p < np; ++p)
      for (int k = 0; k < ns; ++k) {
        const double t = p * slice_rr_[k] / np;
        const double frac =
            t <= ts ? t / rr : kEsFraction + (1 - kEsFraction) * (t - ts) / (slice_rr_[k] - ts);
        PhaseShape s = make_shape(std::min(frac, std::nextafter(1.0, 0.0)));
        s.index = p;
        s.trigger_time_ms = t;
        slice_shapes_[static_cast<std::size_t>(p) * ns + k] = s;
      }
  }
  // Receive coil: a field fixed to the scanner, its gradient direction drawn from the seed.
  const double phi = 2 * kPi * uniform01(opt_.seed, 0xC011, 0);
  coil_dir_ = normalized(Vec3{std::cos(phi), std::sin(phi), 0.25});
  coil_centre_ = geom_.to_patient(
      {0.5 * (geom_.size[0] - 1), 0.5 * (geom_.size[1] - 1), 0.5 * (geom_.size[2] - 1)});
}

double HeartModel::coil_field(const Vec3& p) const {
  if (opt_.coil_shading <= 0) return 1.0;
  const Vec3 d = p - coil_centre_;
  const Vec3 c1 = coil_centre_ + normalized(cross(coil_dir_, Vec3{0, 0, 1})) * 60.0;
  const double g =
      0.75 * std::tanh(dot(d, coil_dir_) / 110.0) + 0.25 * std::cos(norm(p - c1) / 55.0);
  return 1 + opt_.coil_shading * g;
}

Tissue HeartModel::tissue_at(const PhaseShape& s, const Vec3& q, const Vec3& ps) const {
  if (q.z <= s.base_z) {
    if (s.lv_blood.level(q) <= 1) return papillary_at(s, q) ? Tissue::Papillary : Tissue::LvBlood;
    const double lo = s.lv_outer.level(q);
    if (s.rv_blood.level(q) <= 1) {
      if (s.septum_base_mm > 0) {
        const double r = std::hypot(q.x, q.y);
        const double t = septum_at(s, q.z, r > 0 ? std::max(0.0, q.x / r) : 0.0);
        const Ellipsoid sep{s.lv_blood.centre, s.lv_blood.semi_axes + Vec3{t, t, t}};
        if (sep.level(q) > 1) return Tissue::RvBlood;
      } else if (lo > 1) {
        return Tissue::RvBlood;
      }
    }
    if (lo <= 1) return Tissue::LvWall;
    if (s.rv_outer.level(q) <= 1) return Tissue::RvWall;
  } else {
    if (s.ao_radius > 0) {
      const Vec3 v = q - s.ao_base;
      const double sa = dot(v, s.ao_dir);
      if (sa <= s.ao_top_s) {
        const double d2 = dot(v, v) - sa * sa;
        if (d2 <= s.ao_radius * s.ao_radius) {
          if (sa <= s.ao_valve_s) return Tissue::LvBlood;  // LVOT: LV cavity
          if (!s.aortic_valve_open && sa <= s.ao_valve_s + kAoLeaflet) return Tissue::Valve;
          return Tissue::AortaBlood;
        }
        const double ro = s.ao_radius + kAoWall;
        if (d2 <= ro * ro) return Tissue::VesselWall;
      }
    }
    if (s.has_la) {
      if (q.z <= s.base_z + kMitralValve) {
        const Ellipsoid& e = s.lv_blood;
        const double w = (s.base_z - e.centre.z) / e.semi_axes.z, f = std::sqrt(1 - w * w);
        const double u = q.x / (e.semi_axes.x * f), v = q.y / (e.semi_axes.y * f);
        if (u * u + v * v <= 1) return Tissue::Valve;
      }
      if (q.z > s.base_z + kMitralValve) {
        if (s.la_blood.level(q) <= 1) return Tissue::LaBlood;
        if (s.la_outer.level(q) <= 1) return Tissue::VesselWall;
      }
    }
  }
  if (opt_.extra_structure && Ellipsoid{kStomachCentre, kStomachSemi}.level(q) <= 1)
    return Tissue::Extra;
  if (!in_body(ps)) return Tissue::Air;
  if (opt_.thorax) {
    // Static (scanner frame): lungs either side of the heart, fat under the skin.
    const Vec3 c = heart_to_patient_.transform_point({0, 0, 30}) + Vec3{-35, 45, 0};
    const double x = (ps.x - c.x) / 165.0, y = (ps.y - c.y) / 120.0;
    if (x * x + y * y > 0.86) return Tissue::Fat;
    const Ellipsoid right{c + Vec3{-72, 8, 40}, {58, 82, 150}};
    const Ellipsoid left{c + Vec3{92, 22, 40}, {48, 70, 150}};
    if (right.level(ps) <= 1 || left.level(ps) <= 1) return Tissue::Lung;
  }
  return Tissue::Body;
}

bool HeartModel::in_lv_cavity(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  if (q.z <= s.base_z) return s.lv_blood.level(q) <= 1;
  if (s.ao_radius <= 0) return false;
  const Vec3 v = q - s.ao_base;
  const double sa = dot(v, s.ao_dir);
  return sa <= s.ao_valve_s && dot(v, v) - sa * sa <= s.ao_radius * s.ao_radius;
}

bool HeartModel::in_papillary(int phase, const Vec3& p) const {
  const PhaseShape& s = at(phase);
  const Vec3 q = to_heart(p);
  return q.z <= s.base_z && s.lv_blood.level(q) <= 1 && papillary_at(s, q);
}

bool HeartModel::in_la(int phase, const Vec3& p) const {
  return !opt_.is_simple() && tissue(phase, p) == Tissue::LaBlood;
}
bool HeartModel::in_aorta(int phase, const Vec3& p) const {
  return !opt_.is_simple() && tissue(phase, p) == Tissue::AortaBlood;
}
bool HeartModel::in_extra(const Vec3& p) const {
  return opt_.extra_structure && Ellipsoid{kStomachCentre, kStomachSemi}.level(to_heart(p)) <= 1;
}

const PhaseShape& HeartModel::slice_shape(int phase, int slice) const {
  const PhaseShape& s = at(phase);
  if (slice < 0 || slice >= opt_.slices)
    throw std::out_of_range("phantom: slice " + std::to_string(slice) + " out of range 0.." +
                            std::to_string(opt_.slices - 1));
  if (slice_shapes_.empty()) return s;
  return slice_shapes_[static_cast<std::size_t>(phase) * opt_.slices + slice];
}

std::array<double, 2> HeartModel::slice_shift_mm(int slice) const {
  if (slice < 0 || slice >= opt_.slices)
    throw std::out_of_range("phantom: slice " + std::to_string(slice) + " out of range");
  return slice_shift_.empty() ? std::array<double, 2>{0.0, 0.0} : slice_shift_[slice];
}

Vec3 HeartModel::slice_shift_vector(int slice) const {
  const auto sh = slice_shift_mm(slice);
  const Mat4& A = geom_.index_to_patient;
  const Vec3 row = normalized(A.transform_vector({1, 0, 0}));
  const Vec3 col = normalized(A.transform_vector({0, 1, 0}));
  return row * sh[0] + col * sh[1];
}

double HeartModel::slice_rr_ms(int slice) const {
  if (slice < 0 || slice >= opt_.slices)
    throw std::out_of_range("phantom: slice " + std::to_string(slice) + " out of range");
  return slice_rr_.empty() ? nominal_interval_ms() : slice_rr_[slice];
}

double HeartModel::slice_trigger_time_ms(int phase, int slice) const {
  return slice_shape(phase, slice).trigger_time_ms;
}

Tissue HeartModel::image_tissue(int phase, int slice, const Vec3& p) const {
  if (opt_.is_simple()) return tissue(phase, p);
  return tissue_at(slice_shape(phase, slice), to_heart(p - slice_shift_vector(slice)), p);
}

bool HeartModel::in_lv_cavity_image(int phase, int slice, const Vec3& p) const {
  const Tissue t = image_tissue(phase, slice, p);
  return t == Tissue::LvBlood || t == Tissue::Papillary;
}

double HeartModel::cavity_area_mm2(const PhaseShape& s, double z) {
  double area = 0;
  const Ellipsoid& e = s.lv_blood;
  if (z <= s.base_z) {
    const double w = (z - e.centre.z) / e.semi_axes.z;
    if (w > -1 && w < 1) area += kPi * e.semi_axes.x * e.semi_axes.y * (1 - w * w);
  } else if (s.ao_radius > 0) {
    // The tube's section in the plane is an ellipse (semi-axes r / cos(tilt), r), cut by the
    // valve plane along a line: map it to the unit disc, where the cut is a chord.
    const double ct = s.ao_dir.z, st = std::sqrt(std::max(0.0, 1 - ct * ct));
    const double sz = (z - s.ao_base.z) / ct;  // axial coordinate of the axis point at z
    const double r = s.ao_radius;
    if (st < 1e-12) return sz <= s.ao_valve_s ? kPi * r * r : 0.0;
    const double delta = (s.ao_valve_s - sz) * ct / (r * st);
    area += r * r / ct * unit_disc_segment(delta);
  }
  return area;
}

double HeartModel::slice_z(int slice) const {
  return to_heart(geom_.to_patient({0, 0, double(slice)})).z;
}

double HeartModel::lv_volume_in_slabs_ml(int phase) const {
  static const double gx[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                               -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                               0.7966664774136267,  0.9602898564975363};
  static const double gw[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                               0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                               0.2223810344533745, 0.1012285362903763};
  const double thick = geom_.spacing[2];
  double v = 0;
  for (int k = 0; k < opt_.slices; ++k) {
    const PhaseShape& s = slice_shape(phase, k);
    const double zc = slice_z(k);
    if (!opt_.partial_volume) {
      v += cavity_area_mm2(s, zc) * thick;
      continue;
    }
    const double z0 = zc - 0.5 * thick, z1 = zc + 0.5 * thick;
    std::vector<double> br{z0, z1, s.lv_blood.centre.z - s.lv_blood.semi_axes.z, s.base_z};
    if (s.ao_radius > 0) {
      const double ct = s.ao_dir.z, st = std::sqrt(1 - ct * ct);
      for (double sg : {-1.0, 1.0})
        br.push_back(s.ao_base.z + ct * (s.ao_valve_s + sg * s.ao_radius * st / ct));
    }
    std::sort(br.begin(), br.end());
    for (std::size_t b = 0; b + 1 < br.size(); ++b) {
      const double lo = std::max(br[b], z0), hi = std::min(br[b + 1], z1);
      if (hi <= lo) continue;
      const int panels = 32;
      const double h = (hi - lo) / panels;
      for (int pn = 0; pn < panels; ++pn) {
        const double m = lo + (pn + 0.5) * h;
        for (int g = 0; g < 8; ++g) v += 0.5 * h * gw[g] * cavity_area_mm2(s, m + 0.5 * h * gx[g]);
      }
    }
  }
  return v / 1000.0;
}

Vec3 HeartModel::rv_centre(int phase) const {
  // A point at the middle of the RV blood pool's mid-ventricular section, on the heart x axis
  // between the septum and the RV free wall.
  const PhaseShape& s = at(phase);
  const double z = 0.5 * s.base_z;
  auto half = [&](const Ellipsoid& e) {
    const double w = (z - e.centre.z) / e.semi_axes.z;
    return e.semi_axes.x * std::sqrt(std::max(0.0, 1 - w * w));
  };
  double sept = half(s.lv_outer);
  if (s.septum_base_mm > 0) {
    const double t = septum_at(s, z);
    sept = half(Ellipsoid{s.lv_blood.centre, s.lv_blood.semi_axes + Vec3{t, t, t}});
  }
  const double far = s.rv_blood.centre.x + half(s.rv_blood);
  return to_patient({0.5 * (sept + far), 0, z});
}

Vec3 HeartModel::la_centre(int phase) const {
  const PhaseShape& s = at(phase);
  if (s.has_la) return to_patient(s.la_blood.centre);
  return to_patient({-8.0, -6.0, s.base_z + 12.0});
}

Vec3 HeartModel::aortic_valve_centre(int phase) const {
  const PhaseShape& s = at(phase);
  if (s.ao_radius <= 0) return to_patient({7.0, -1.0, s.base_z});
  return to_patient(s.ao_base + s.ao_dir * s.ao_valve_s);
}

Vec3 HeartModel::aorta_centre(int phase) const {
  const PhaseShape& s = at(phase);
  if (s.ao_radius <= 0) return aortic_valve_centre(phase);
  return to_patient(s.ao_base + s.ao_dir * (0.5 * (s.ao_valve_s + kAoLeaflet + s.ao_top_s)));
}

Vec3 HeartModel::extra_centre() const {
  return to_patient(kStomachCentre);
}

ojson HeartModel::realism_truth() const {
  ojson r;
  r["realism"] = opt_.realism;
  r["params"] = ojson{{"outflow_tract", opt_.outflow_tract},
                      {"left_atrium", opt_.left_atrium},
                      {"rv_wrap", opt_.rv_wrap},
                      {"papillary", opt_.papillary},
                      {"extra_structure", opt_.extra_structure},
                      {"thorax", opt_.thorax},
                      {"coil_shading", opt_.coil_shading},
                      {"flow_voids", opt_.flow_voids},
                      {"slice_shift_mm", opt_.slice_shift_mm},
                      {"hrv", opt_.hrv},
                      {"partial_volume", opt_.partial_volume},
                      {"snr", opt_.snr}};
  r["conventions"] =
      "lv_volume_ml: the LV cavity of the phase's nominal state, bounded by the endocardium and "
      "the mitral (base_z) and aortic valve planes, papillary muscles and trabeculae included. "
      "lv_volume_in_slabs_ml: the cavity the images hold (each slab at its own slice's state; "
      "differs from lv_volume_ml only by heart-rate variability and coverage). Slice shifts: "
      "shift_mm = [along +i, along +j] (i = the image row direction, DICOM IOP's first vector): "
      "the anatomy of that slice appears displaced by it in the image. Cavity masks: "
      "lv_cavity_masks.image is the truth of the images as written (shifts applied), "
      "lv_cavity_masks.corrected the same with every shift removed. Positions are patient LPS "
      "mm of the unshifted anatomy.";
  ojson slices = ojson::array();
  for (int k = 0; k < opt_.slices; ++k) {
    ojson tt = ojson::array(), cf = ojson::array();
    for (int p = 0; p < opt_.phases; ++p) {
      tt.push_back(slice_trigger_time_ms(p, k));
      cf.push_back(slice_shape(p, k).cycle_fraction);
    }
    const auto sh = slice_shift_mm(k);
    slices.push_back(ojson{{"index", k},
                           {"heart_z_mm", slice_z(k)},
                           {"shift_mm", ojson::array({sh[0], sh[1]})},
                           {"shift_patient_mm", vec_json(slice_shift_vector(k))},
                           {"rr_ms", slice_rr_ms(k)},
                           {"trigger_times_ms", tt},
                           {"cycle_fractions", cf}});
  }
  r["slices"] = slices;
  if (opt_.extra_structure)
    r["extra_structure"] = ojson{{"kind", "stomach"},
                                 {"centre_patient_mm", vec_json(extra_centre())},
                                 {"heart_frame", ellipsoid_json({kStomachCentre, kStomachSemi})}};
  r["coil"] = ojson{{"amplitude", opt_.coil_shading},
                    {"direction", vec_json(coil_dir_)},
                    {"centre", vec_json(coil_centre_)},
                    {"model",
                     "1 + amplitude * (0.75 tanh(dot(p - centre, direction) / 110) + 0.25 cos(|p - "
                     "c1| / 55)), c1 = centre + 60 * normalized(direction x z)"}};
  return r;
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
    if (!opt_.is_simple()) {
      ojson& e = ph.back();
      const int p = s.index;
      e["lvot_volume_ml"] = s.lvot_volume_ml;
      e["lv_volume_in_slabs_ml"] = lv_volume_in_slabs_ml(p);
      e["lv_wall_mm"] = s.lv_wall_mm;
      e["septum_base_mm"] = s.septum_base_mm > 0 ? s.septum_base_mm : s.lv_wall_mm;
      e["contraction"] = s.contraction;
      e["aortic_valve_open"] = s.aortic_valve_open;
      e["flow_void"] = s.flow_void;
      ojson pos{{"rv", vec_json(rv_centre(p))},
                {"la", vec_json(la_centre(p))},
                {"aortic_valve", vec_json(aortic_valve_centre(p))},
                {"aorta", vec_json(aorta_centre(p))}};
      if (opt_.extra_structure) pos["extra"] = vec_json(extra_centre());
      e["positions_patient_mm"] = pos;
      ojson& sh = e["shape"];
      if (s.ao_radius > 0)
        sh["aorta"] = ojson{{"base", vec_json(s.ao_base)}, {"dir", vec_json(s.ao_dir)},
                            {"radius", s.ao_radius},       {"valve_s", s.ao_valve_s},
                            {"top_s", s.ao_top_s},         {"wall_mm", kAoWall},
                            {"leaflet_mm", kAoLeaflet}};
      if (s.has_la) {
        sh["la_blood"] = ellipsoid_json(s.la_blood);
        sh["la_outer"] = ellipsoid_json(s.la_outer);
        sh["mitral_valve_mm"] = kMitralValve;
      }
      ojson pap = ojson::array();
      for (const auto& c : s.papillary)
        pap.push_back(ojson{{"a", vec_json(c.a)}, {"b", vec_json(c.b)}, {"r", c.r}});
      if (!pap.empty()) sh["papillary"] = pap;
      if (s.trabecula_depth_mm > 0) sh["trabecula_depth_mm"] = s.trabecula_depth_mm;
    }
  }
  j["phases"] = ph;
  if (!opt_.is_simple()) j["realism"] = realism_truth();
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
  if (!m.opt_.is_simple()) {
    // The realistic phantom is rebuilt from its options (deterministic for a seed); its stored
    // shapes are informative. The frame must agree with the file's.
    HeartModel r(m.opt_);
    const ojson& a = field(t, "heart_to_patient", "truth");
    for (int i = 0; i < 16; ++i)
      if (!a.is_array() || a.size() != 16 || !a[i].is_number() ||
          std::abs(a[i].get<double>() - r.heart_to_patient_.m[i]) > 1e-9)
        throw std::invalid_argument(
            "phantom truth: heart_to_patient does not match the one its options give");
    return r;
  }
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
