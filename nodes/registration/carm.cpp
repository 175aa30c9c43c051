// Implementation of the C-arm projection geometry (see carm.hpp for the conventions).
#include "nodes/registration/carm.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "nodes/registration/rigid.hpp"

namespace cathflow::registration {

namespace {
std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}
}  // namespace

std::vector<std::string> geometry_problems(const CArmGeometry& g) {
  std::vector<std::string> p;
  auto finite = [&](const char* field, double v) {
    if (!std::isfinite(v))
      p.push_back(std::string(field) + ": expected a finite number, found " + num(v));
    return std::isfinite(v);
  };
  if (finite("primary_angle_deg", g.primary_angle_deg) &&
      (g.primary_angle_deg < -180 || g.primary_angle_deg > 180))
    p.push_back("primary_angle_deg: expected -180..180 degrees (LAO +, RAO -), found " +
                num(g.primary_angle_deg));
  if (finite("secondary_angle_deg", g.secondary_angle_deg) &&
      (g.secondary_angle_deg < -90 || g.secondary_angle_deg > 90))
    p.push_back("secondary_angle_deg: expected -90..90 degrees (cranial +, caudal -), found " +
                num(g.secondary_angle_deg));
  const bool sid_ok = finite("source_to_image_mm", g.source_to_image_mm);
  const bool sod_ok = finite("source_to_isocentre_mm", g.source_to_isocentre_mm);
  if (sod_ok && g.source_to_isocentre_mm <= 0)
    p.push_back("source_to_isocentre_mm: expected > 0 mm, found " + num(g.source_to_isocentre_mm));
  if (sid_ok && sod_ok && g.source_to_image_mm <= g.source_to_isocentre_mm)
    p.push_back("source_to_image_mm: expected more than source_to_isocentre_mm (" +
                num(g.source_to_isocentre_mm) +
                " mm: the detector lies beyond the isocentre), found " + num(g.source_to_image_mm));
  for (int i = 0; i < 2; ++i) {
    const char* f =
        i == 0 ? "pixel_spacing_mm[0] (u, column spacing)" : "pixel_spacing_mm[1] (v, row spacing)";
    if (finite(f, g.pixel_spacing_mm[i]) && g.pixel_spacing_mm[i] <= 0)
      p.push_back(std::string(f) + ": expected > 0 mm, found " + num(g.pixel_spacing_mm[i]));
  }
  if (g.width < 1) p.push_back("width: expected >= 1 pixel, found " + std::to_string(g.width));
  if (g.height < 1) p.push_back("height: expected >= 1 pixel, found " + std::to_string(g.height));
  if (g.principal_point) {
    finite("principal_point[0]", (*g.principal_point)[0]);
    finite("principal_point[1]", (*g.principal_point)[1]);
  }
  return p;
}

CArmAxes carm_axes(double primary_angle_deg, double secondary_angle_deg) {
  // (u, v, d) = Rz(alpha) Rx(-beta) applied to the AP axes. Written out in closed form so that
  // exact angles (0, 90) give exact zeros where the trigonometry allows.
  const double a = primary_angle_deg * kDegToRad, b = secondary_angle_deg * kDegToRad;
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
  CArmAxes ax;
  // Rx(-beta): u0 = (1,0,0) -> (1,0,0); v0 = (0,0,-1) -> (0,-sb,-cb); d0 = (0,-1,0) -> (0,-cb,sb).
  // Rz(alpha): (x, y, z) -> (x ca - y sa, x sa + y ca, z).
  ax.u = {ca, sa, 0};
  ax.v = {sb * sa, -sb * ca, -cb};
  ax.d = {cb * sa, -cb * ca, sb};
  return ax;
}

Vec3 source_position(const CArmGeometry& g) {
  return carm_axes(g.primary_angle_deg, g.secondary_angle_deg).d * (-g.source_to_isocentre_mm);
}

Vec3 detector_centre(const CArmGeometry& g) {
  return carm_axes(g.primary_angle_deg, g.secondary_angle_deg).d *
         (g.source_to_image_mm - g.source_to_isocentre_mm);
}

Vec3 detector_point(const CArmGeometry& g, double u, double v) {
  const CArmAxes ax = carm_axes(g.primary_angle_deg, g.secondary_angle_deg);
  const auto pp = g.principal_point_or_centre();
  return detector_centre(g) + ax.u * ((u - pp[0]) * g.pixel_spacing_mm[0]) +
         ax.v * ((v - pp[1]) * g.pixel_spacing_mm[1]);
}

Projection carm_projection(const CArmGeometry& g, const std::string& from) {
  const auto problems = geometry_problems(g);
  if (!problems.empty()) {
    std::string msg = "invalid C-arm geometry:";
    for (const auto& s : problems) msg += "\n  " + s;
    throw std::invalid_argument(msg);
  }
  const CArmAxes ax = carm_axes(g.primary_angle_deg, g.secondary_angle_deg);
  const Vec3 s = ax.d * (-g.source_to_isocentre_mm);
  const auto pp = g.principal_point_or_centre();
  const double fu = g.source_to_image_mm / g.pixel_spacing_mm[0];
  const double fv = g.source_to_image_mm / g.pixel_spacing_mm[1];
  // For X in the carm frame with q = X - S: depth w = d.q, u = cu + fu (u.q) / w, v likewise.
  const Vec3 r0 = ax.u * fu + ax.d * pp[0];
  const Vec3 r1 = ax.v * fv + ax.d * pp[1];
  const Vec3 r2 = ax.d;
  Projection p;
  p.P = {r0.x, r0.y,        r0.z, -dot(r0, s), r1.x, r1.y,
         r1.z, -dot(r1, s), r2.x, r2.y,        r2.z, -dot(r2, s)};
  p.from = from;
  p.width = g.width;
  p.height = g.height;
  p.pixel_spacing = g.pixel_spacing_mm;
  p.principal_point = pp;
  p.source_to_image_mm = g.source_to_image_mm;
  p.source_to_isocentre_mm = g.source_to_isocentre_mm;
  return p;
}

double pixel_size_at_isocentre_mm(const Projection& p) {
  if (p.source_to_image_mm <= 0 || p.source_to_isocentre_mm <= 0) return 0;
  return 0.5 * (p.pixel_spacing[0] + p.pixel_spacing[1]) * p.source_to_isocentre_mm /
         p.source_to_image_mm;
}

std::string clinical_angles(double primary_angle_deg, double secondary_angle_deg) {
  char buf[96];
  const char* pa = primary_angle_deg > 0 ? "LAO" : (primary_angle_deg < 0 ? "RAO" : "AP");
  if (secondary_angle_deg == 0)
    std::snprintf(buf, sizeof buf, "%s %.1f", pa, std::abs(primary_angle_deg));
  else
    std::snprintf(buf, sizeof buf, "%s %.1f / %s %.1f", pa, std::abs(primary_angle_deg),
                  secondary_angle_deg > 0 ? "CRA" : "CAU", std::abs(secondary_angle_deg));
  return buf;
}

std::string describe(const CArmGeometry& g) {
  std::ostringstream os;
  const auto pp = g.principal_point_or_centre();
  os << clinical_angles(g.primary_angle_deg, g.secondary_angle_deg) << " (primary "
     << num(g.primary_angle_deg) << " deg, secondary " << num(g.secondary_angle_deg)
     << " deg), SID " << num(g.source_to_image_mm) << " mm, SOD " << num(g.source_to_isocentre_mm)
     << " mm, detector " << g.width << " x " << g.height << " px at " << num(g.pixel_spacing_mm[0])
     << " x " << num(g.pixel_spacing_mm[1]) << " mm, principal point (" << num(pp[0]) << ", "
     << num(pp[1]) << ") px";
  return os.str();
}

std::string describe(const Projection& p) {
  std::ostringstream os;
  os << "Projection from '" << p.from << "' to " << p.width << " x " << p.height << " px (spacing "
     << num(p.pixel_spacing[0]) << " x " << num(p.pixel_spacing[1]) << " mm, principal point ("
     << num(p.principal_point[0]) << ", " << num(p.principal_point[1]) << "), SID "
     << num(p.source_to_image_mm) << " mm, SOD " << num(p.source_to_isocentre_mm) << " mm, "
     << num(pixel_size_at_isocentre_mm(p)) << " mm/px at the isocentre), P =";
  char buf[160];
  for (int r = 0; r < 3; ++r) {
    std::snprintf(buf, sizeof buf, "\n  [%14.6f %14.6f %14.6f %16.6f]", p.P[r * 4], p.P[r * 4 + 1],
                  p.P[r * 4 + 2], p.P[r * 4 + 3]);
    os << buf;
  }
  return os.str();
}

}  // namespace cathflow::registration
