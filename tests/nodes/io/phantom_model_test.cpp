// Tests of the analytic heart model (core/phantom/phantom_model.hpp): volume curve, exactness of
// the volumes against independent quadratures, exactness of the surface distance against brute
// force, geometry, and the truth.json round trip.
#include "core/phantom/phantom_model.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::phantom;

namespace {

// Independent LV volume: midpoint rule along z of the exact cross-section area.
double lv_volume_by_slices(const PhaseShape& s) {
  const Ellipsoid& e = s.lv_blood;
  const double z0 = e.centre.z - e.semi_axes.z, z1 = std::min(s.base_z, e.centre.z + e.semi_axes.z);
  const int n = 200000;
  const double h = (z1 - z0) / n;
  double v = 0;
  for (int i = 0; i < n; ++i) {
    const double w = (z0 + (i + 0.5) * h - e.centre.z) / e.semi_axes.z;
    v += std::numbers::pi * e.semi_axes.x * e.semi_axes.y * (1 - w * w) * h;
  }
  return v / 1000.0;
}

// Independent RV volume: 2-D midpoint rule over (x, z) of the y-chord of the crescent (both
// ellipsoids are centred on y = 0, so the chord of "RV minus LV outer" is 2 max(0, yr - yl)).
double rv_volume_by_chords(const PhaseShape& s, int n) {
  const Ellipsoid& r = s.rv_blood;
  const Ellipsoid& l = s.lv_outer;
  const double x0 = r.centre.x - r.semi_axes.x, x1 = r.centre.x + r.semi_axes.x;
  const double z0 = r.centre.z - r.semi_axes.z, z1 = std::min(s.base_z, r.centre.z + r.semi_axes.z);
  const double hx = (x1 - x0) / n, hz = (z1 - z0) / n;
  auto half = [](const Ellipsoid& e, double x, double z) {
    const double u = (x - e.centre.x) / e.semi_axes.x, w = (z - e.centre.z) / e.semi_axes.z;
    const double q = 1 - u * u - w * w;
    return q > 0 ? e.semi_axes.y * std::sqrt(q) : 0.0;
  };
  double v = 0;
  for (int k = 0; k < n; ++k) {
    const double z = z0 + (k + 0.5) * hz;
    for (int i = 0; i < n; ++i) {
      const double x = x0 + (i + 0.5) * hx;
      v += 2 * std::max(0.0, half(r, x, z) - half(l, x, z));
    }
  }
  return v * hx * hz / 1000.0;
}

// Brute-force distance to the LV blood-pool surface (heart frame samples of patch and cap).
double brute_distance(const HeartModel& m, int phase, const Vec3& p) {
  const PhaseShape& s = m.shape(phase);
  const Ellipsoid& e = s.lv_blood;
  const Vec3 q = m.to_heart(p);
  double best = 1e300;
  const int nt = 700, np = 700;
  const double zc = s.base_z;
  for (int i = 0; i <= nt; ++i) {
    const double th = std::numbers::pi * i / nt;  // polar angle from the apex
    for (int j = 0; j < np; ++j) {
      const double ph = 2 * std::numbers::pi * j / np;
      const Vec3 x{e.centre.x + e.semi_axes.x * std::sin(th) * std::cos(ph),
                   e.centre.y + e.semi_axes.y * std::sin(th) * std::sin(ph),
                   e.centre.z - e.semi_axes.z * std::cos(th)};
      if (x.z <= zc) best = std::min(best, norm(x - q));
    }
  }
  // Cap: disc of the plane inside the ellipse.
  const double w = (zc - e.centre.z) / e.semi_axes.z, f = std::sqrt(1 - w * w);
  const double ra = e.semi_axes.x * f, rb = e.semi_axes.y * f;
  for (int i = 0; i <= 300; ++i)
    for (int j = 0; j < 400; ++j) {
      const double r = double(i) / 300, ph = 2 * std::numbers::pi * j / 400;
      const Vec3 x{ra * r * std::cos(ph), rb * r * std::sin(ph), zc};
      best = std::min(best, norm(x - q));
    }
  return best;
}

}  // namespace

TEST_CASE("phantom volume curve is realistic", "[phantom]") {
  const HeartModel m{PhantomOptions{}};
  REQUIRE(m.phase_count() == 20);
  double edv = 0, esv = 1e9;
  int es = -1;
  for (int p = 0; p < m.phase_count(); ++p) {
    edv = std::max(edv, m.lv_volume_ml(p));
    if (m.lv_volume_ml(p) < esv) {
      esv = m.lv_volume_ml(p);
      es = p;
    }
  }
  CHECK(edv >= 120);
  CHECK(edv <= 140);
  CHECK(esv >= 50);
  CHECK(esv <= 60);
  const double ef = (edv - esv) / edv;
  CHECK(ef >= 0.55);
  CHECK(ef <= 0.60);
  const double es_fraction = double(es) / m.phase_count();
  CHECK(es_fraction > 0.28);
  CHECK(es_fraction < 0.40);
  CHECK(m.lv_volume_ml(0) == Approx(edv));
  // RV: realistic range, ejects too, and the myocardium is incompressible.
  CHECK(m.rv_volume_ml(0) > 100);
  CHECK(m.rv_volume_ml(0) < 180);
  CHECK(m.rv_volume_ml(es) < 0.6 * m.rv_volume_ml(0));
  for (int p = 0; p < m.phase_count(); ++p)
    CHECK(m.lv_myocardium_volume_ml(p) == Approx(120).epsilon(1e-9));
  // Trigger times are evenly spread over the RR interval.
  CHECK(m.nominal_interval_ms() == Approx(60000.0 / 70));
  CHECK(m.trigger_time_ms(10) == Approx(m.nominal_interval_ms() / 2));
}

TEST_CASE("phantom volumes agree with independent quadratures to < 0.05 %", "[phantom]") {
  const HeartModel m{PhantomOptions{}};
  for (int p : {0, 7, 13}) {
    const PhaseShape& s = m.shape(p);
    INFO("phase " << p);
    CHECK(std::abs(lv_volume_by_slices(s) / s.lv_volume_ml - 1) < 1e-6);
    const double rv = rv_volume_by_chords(s, 2500);
    CHECK(std::abs(rv / s.rv_volume_ml - 1) < 5e-4);
  }
}

TEST_CASE("phantom membership matches the anatomy", "[phantom]") {
  const HeartModel m{PhantomOptions{}};
  const PhaseShape& s = m.shape(0);
  // The LV centre is blood, a point within the wall thickness is myocardium, the RV is beside it.
  const Vec3 centre = m.to_patient(s.lv_blood.centre);
  CHECK(m.in_lv_blood(0, centre));
  CHECK(!m.in_lv_wall(0, centre));
  const double mid_wall = 0.5 * (s.lv_blood.semi_axes.y + s.lv_outer.semi_axes.y);
  const Vec3 wall = m.to_patient(s.lv_blood.centre + Vec3{0, -mid_wall, 0});
  CHECK(m.in_lv_wall(0, wall));
  CHECK(!m.in_lv_blood(0, wall));
  const Vec3 rv = m.to_patient(s.lv_blood.centre + Vec3{s.lv_outer.semi_axes.x + 8, 0, 0});
  CHECK(m.in_rv_blood(0, rv));
  CHECK(m.tissue(0, rv) == Tissue::RvBlood);
  // Above the base plane nothing of the heart is left.
  const Vec3 above = m.to_patient(Vec3{0, 0, s.base_z + 0.5});
  CHECK(!m.in_lv_blood(0, above));
  CHECK(!m.in_lv_wall(0, above));
  CHECK(m.tissue(0, above) == Tissue::Body);
  // The blood pool is inside the myocardium: sample points of the blood are never RV.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-80, 80);
  for (int i = 0; i < 20000; ++i) {
    const Vec3 p = centre + Vec3{u(rng), u(rng), u(rng)};
    const int n = int(m.in_lv_blood(3, p)) + int(m.in_lv_wall(3, p)) + int(m.in_rv_blood(3, p)) +
                  int(m.in_rv_wall(3, p));
    REQUIRE(n <= 1);
  }
}

TEST_CASE("phantom surface distance is exact", "[phantom]") {
  for (bool oblique : {false, true}) {
    PhantomOptions o;
    o.oblique = oblique;
    const HeartModel m{o};
    std::mt19937_64 rng(7);
    const PhaseShape& s = m.shape(5);
    const Vec3 c = s.lv_blood.centre;
    std::uniform_real_distribution<double> u(-1, 1);
    for (int i = 0; i < 24; ++i) {
      // Points inside, near the surface, near the base cap and rim, and far outside.
      const double scale = i < 8 ? 20 : (i < 16 ? 45 : 90);
      Vec3 q = c + Vec3{u(rng) * scale, u(rng) * scale, u(rng) * scale};
      if (i % 6 == 0) q.z = s.base_z + u(rng) * 3;  // around the base plane
      const Vec3 p = m.to_patient(q);
      const double d = m.lv_blood_surface_distance(5, p);
      const double b = brute_distance(m, 5, p);
      INFO("oblique " << oblique << " point " << i << " d " << d << " brute " << b);
      CHECK(d <= b + 1e-9);  // never farther than a surface sample
      CHECK(b - d < 0.25);   // and the samples (spacing ~0.3 mm) come close to it
      // The closest point is on the surface and at that distance.
      const Vec3 x = m.lv_blood_closest_point(5, p);
      CHECK(norm(x - p) == Approx(d).margin(1e-9));
      const Vec3 xh = m.to_heart(x);
      const bool on_patch = std::abs(s.lv_blood.level(xh) - 1) < 1e-9 && xh.z <= s.base_z + 1e-9;
      const bool on_cap = std::abs(xh.z - s.base_z) < 1e-9 && s.lv_blood.level(xh) <= 1 + 1e-9;
      CHECK((on_patch || on_cap));
      CHECK((m.lv_blood_signed_distance(5, p) < 0) == m.in_lv_blood(5, p));
    }
  }
  // Degenerate positions: the centre, on the axis, exactly on the surface.
  const HeartModel m{PhantomOptions{}};
  const PhaseShape& s = m.shape(0);
  const Vec3 c = s.lv_blood.centre;
  CHECK(m.lv_blood_surface_distance(0, m.to_patient(c)) ==
        Approx(std::min(s.lv_blood.semi_axes.y, s.base_z - c.z)));  // side wall or base cap
  CHECK(m.lv_blood_surface_distance(0, m.to_patient({0, 0, -5})) == Approx(5));
  CHECK(m.lv_blood_surface_distance(0, m.to_patient(c + Vec3{s.lv_blood.semi_axes.x, 0, 0})) ==
        Approx(0).margin(1e-9));
}

TEST_CASE("phantom geometry and truth round trip", "[phantom]") {
  PhantomOptions o;
  o.oblique = true;
  o.phases = 8;
  const HeartModel m{o};
  const VolumeGeometry g = m.geometry();
  CHECK(g.size == std::array<int, 3>{256, 256, 12});
  const Vec3 cx = g.index_to_patient.transform_vector({1, 0, 0});
  const Vec3 cy = g.index_to_patient.transform_vector({0, 1, 0});
  const Vec3 cz = g.index_to_patient.transform_vector({0, 0, 1});
  CHECK(norm(cx) == Approx(1.5));
  CHECK(norm(cz) == Approx(8.0));
  CHECK(dot(cx, cy) == Approx(0).margin(1e-12));
  CHECK(dot(normalized(cross(cx, cy)), normalized(cz)) == Approx(1));
  // The short-axis slice normal is the heart's long axis, and it is oblique.
  const Vec3 axis = m.heart_to_patient().transform_vector({0, 0, 1});
  CHECK(dot(normalized(cz), axis) == Approx(1));
  CHECK(std::abs(axis.z) < 0.9);
  // The heart is inside the field of view.
  const Vec3 apex_ijk = inverse(g.index_to_patient).transform_point(m.to_patient({0, 0, 0}));
  CHECK(apex_ijk.x > 0);
  CHECK(apex_ijk.x < 255);
  CHECK(apex_ijk.z > 0);

  const auto t = m.truth();
  CHECK(t["format"] == "cathflow-phantom-truth");
  CHECK(t["phases"].size() == 8);
  const HeartModel r = HeartModel::from_truth(nlohmann::ordered_json::parse(t.dump()));
  CHECK(max_abs_diff(r.geometry().index_to_patient, g.index_to_patient) == 0);
  CHECK(r.phase_count() == 8);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-70, 70);
  const Vec3 c = m.to_patient({10, 0, 30});
  for (int p = 0; p < 8; ++p) {
    CHECK(r.lv_volume_ml(p) == Approx(m.lv_volume_ml(p)).epsilon(1e-12));
    CHECK(r.rv_volume_ml(p) == Approx(m.rv_volume_ml(p)).epsilon(1e-12));
    CHECK(r.trigger_time_ms(p) == m.trigger_time_ms(p));
    for (int i = 0; i < 200; ++i) {
      const Vec3 q = c + Vec3{u(rng), u(rng), u(rng)};
      REQUIRE(r.tissue(p, q) == m.tissue(p, q));
      REQUIRE(r.lv_blood_surface_distance(p, q) == Approx(m.lv_blood_surface_distance(p, q)));
    }
  }
  // Bad truth and options give clear errors.
  auto bad = t;
  bad["version"] = 2;
  CHECK_THROWS_WITH(HeartModel::from_truth(bad), Catch::Contains("version"));
  bad = t;
  bad["phases"][0]["shape"].erase("lv_blood");
  CHECK_THROWS_WITH(HeartModel::from_truth(bad), Catch::Contains("lv_blood"));
  PhantomOptions wrong;
  wrong.contrast = "bright";
  CHECK_THROWS_WITH(HeartModel{wrong}, Catch::Contains("contrast") && Catch::Contains("bright"));
}
