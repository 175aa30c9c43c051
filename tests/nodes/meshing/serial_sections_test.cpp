// tests/nodes/meshing/serial_sections_test.cpp — meshing.SerialSectionSurface (Boissonnat's
// Delaunay reconstruction from serial sections): validity (closed, 2-manifold, oriented, no
// self-intersection by CGAL PMP) on every phantom phase, a Y branch, a branch that ends, a hole
// that opens and closes, a through hole, a one-slice stack and slices with very different point
// counts; exact interpolation of the contours; accuracy on the analytic phantom (volume, mean
// surface error between slices against the chord bound); the node and its errors.
#include "nodes/meshing/serial_sections.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "contour_stacks.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/meshing/contour_filter.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::meshing;

namespace {

Mesh build(const ContourStack& st, SerialSectionReport* rep = nullptr, double end = 0) {
  SerialSectionOptions o;
  o.end_thickness_mm = end;
  return serial_section_surface(st, o, rep);
}

ContourStack cylinder(int slices, int n, double r = 10, double dz = 5) {
  ContourStack st;
  for (int k = 0; k < slices; ++k) {
    ContourSlice s = test::axial_slice(k, k * dz);
    s.contours.push_back(test::ellipse(0, 0, r, r, k * dz, n));
    st.slices.push_back(std::move(s));
  }
  return st;
}

}  // namespace

TEST_CASE("a cylinder: closed surface through every contour point, volume of the disks",
          "[meshing][serial_sections]") {
  const ContourStack st = cylinder(6, 48);
  SerialSectionReport rep;
  const Mesh m = build(st, &rep);
  test::check_valid_surface(m);
  CHECK(test::missing_contour_points(st, m) == 0);
  CHECK(rep.slices == 6);
  CHECK(rep.medial_points == 0);
  // Ends extruded by half the spacing: the prism of the 48-gon, 6 slabs of 5 mm.
  const double area = 0.5 * 48 * 100 * std::sin(2 * M_PI / 48);
  CHECK(enclosed_volume_mm3(m) == Approx(area * 30).epsilon(1e-9));
  // Every vertex lies on a slice or an end plane.
  for (const auto& v : m.vertices) {
    const double q = (v.z + 2.5) / 2.5;
    CHECK(std::abs(q - std::round(q)) < 1e-9);
  }
}

TEST_CASE("every phantom phase on the image slices: valid and interpolating",
          "[meshing][serial_sections][phantom]") {
  const phantom::HeartModel model{phantom::PhantomOptions{}};
  double worst = 0;
  std::size_t tri = 0, fewest = 99;
  for (int p = 0; p < model.phase_count(); ++p) {
    const ContourStack st = test::phantom_lv_stack(model, p);
    REQUIRE(st.slices.size() >= 5);
    fewest = std::min(fewest, st.slices.size());
    const Mesh m = build(st);
    INFO("phase " << p << ": " << st.slices.size() << " slices");
    test::check_valid_surface(m);
    CHECK(test::missing_contour_points(st, m, 1e-9) == 0);
    // Between the end slabs the surface interpolates linearly; overall it is close to the
    // method of disks on the same sections.
    CHECK(enclosed_volume_mm3(m) == Approx(stack_volume_mm3(st)).epsilon(0.02));
    worst = std::max(worst, std::abs(enclosed_volume_mm3(m) / 1000 / model.lv_volume_ml(p) - 1));
    tri += m.triangles.size();
  }
  std::printf(
      "serial sections, phantom LV on its 8 mm image slices (%zu to 9 per phase, exact "
      "sections, 96 points): worst volume error %.2f %%, %.0f triangles per mesh\n",
      fewest, 100 * worst, double(tri) / model.phase_count());
}

TEST_CASE("accuracy on the phantom: volume within 5 % with 8 or more slices",
          "[meshing][serial_sections][phantom]") {
  const phantom::HeartModel model{phantom::PhantomOptions{}};
  for (int n : {8, 12, 16}) {
    double worst = 0;
    for (int p = 0; p < model.phase_count(); ++p) {
      const ContourStack st = test::phantom_lv_stack_even(model, p, n);
      const Mesh m = build(st);
      INFO(n << " slices, phase " << p);
      const double e = std::abs(enclosed_volume_mm3(m) / 1000 / model.lv_volume_ml(p) - 1);
      CHECK(e <= 0.05);
      worst = std::max(worst, e);
    }
    std::printf(
        "serial sections, phantom LV, %d slices apex to base: worst volume error over 20 "
        "phases %.2f %%\n",
        n, 100 * worst);
  }
}

TEST_CASE("accuracy between slices against the chord bound",
          "[meshing][serial_sections][phantom]") {
  // Between the first and last slice the surface is piecewise linear between exact sections;
  // its distance to the true surface is bounded by the chord (sagitta) of the meridian
  // profile between two slices, plus the polygon's own chord error in the plane.
  const phantom::HeartModel model{phantom::PhantomOptions{}};
  for (int p : {0, 7, 14}) {
    const ContourStack st = test::phantom_lv_stack(model, p, 128);
    const Mesh m = build(st);
    const phantom::PhaseShape& s = model.shape(p);
    const PlaneFrame f = stack_frame(st);
    double zmin = 1e300, zmax = -1e300;
    for (const auto& sl : st.slices)
      zmin = std::min(zmin, f.height(sl.origin)), zmax = std::max(zmax, f.height(sl.origin));
    // Surface samples strictly between the end slices.
    const meshing::SurfaceSamples ss = meshing::sample_surface(m, 2.0);
    double sum = 0, wsum = 0, mx = 0;
    for (std::size_t i = 0; i < ss.points.size(); ++i) {
      const double h = f.height(ss.points[i]);
      if (h <= zmin + 1e-6 || h >= zmax - 1e-6) continue;
      const double d = model.lv_blood_surface_distance(p, ss.points[i]);
      sum += d * ss.weights[i], wsum += ss.weights[i], mx = std::max(mx, d);
    }
    // Chord bound: the largest gap between the meridian ellipse and its chords between
    // consecutive slices (both semi-axes), plus the in-plane polygon sagitta.
    const double a = std::max(s.lv_blood.semi_axes.x, s.lv_blood.semi_axes.y),
                 c = s.lv_blood.semi_axes.z;
    std::vector<double> zs;
    for (const auto& sl : st.slices) zs.push_back(model.to_heart(sl.origin).z);
    std::sort(zs.begin(), zs.end());
    double bound = 0;
    auto r = [&](double z) {
      const double w = (z - s.lv_blood.centre.z) / c;
      return a * std::sqrt(std::max(0.0, 1 - w * w));
    };
    for (std::size_t k = 0; k + 1 < zs.size(); ++k)
      for (int j = 1; j < 20; ++j) {
        const double t = j / 20.0, z = zs[k] + t * (zs[k + 1] - zs[k]);
        bound = std::max(bound, r(z) - ((1 - t) * r(zs[k]) + t * r(zs[k + 1])));
      }
    const double polygon_sagitta = a * (1 - std::cos(M_PI / 128));
    const double mean = sum / wsum;
    std::printf(
        "serial sections, phantom phase %d: mean error between slices %.3f mm, max %.3f "
        "mm; chord bound %.3f mm (+ %.3f mm in-plane)\n",
        p, mean, mx, bound, polygon_sagitta);
    CHECK(mean <= bound + polygon_sagitta);
    CHECK(mx <= 1.5 * (bound + polygon_sagitta) + 0.05);
  }
}

TEST_CASE("Y branch: one contour splits into two", "[meshing][serial_sections]") {
  ContourStack st;
  for (int k = 0; k < 6; ++k) {
    const double z = 6.0 * k;
    ContourSlice s = test::axial_slice(k, z);
    if (k < 3) {
      s.contours.push_back(test::ellipse(0, 0, 20, 10, z, 60));
    } else {
      s.contours.push_back(test::ellipse(-11, 0, 8, 8, z, 40));
      s.contours.push_back(test::ellipse(11, 0, 8, 8, z, 40));
    }
    st.slices.push_back(std::move(s));
  }
  SerialSectionReport rep;
  const Mesh m = build(st, &rep);
  test::check_valid_surface(m);
  CHECK(test::missing_contour_points(st, m) == 0);
  // And the other way up (two merge into one), with a third branch that has no counterpart and
  // ends as a cone on the next slice (a medial point is added there).
  ContourStack up;
  for (int k = 0; k < 6; ++k) {
    const double z = 6.0 * k;
    ContourSlice s = test::axial_slice(k, z);
    if (k >= 3) {
      s.contours.push_back(test::ellipse(0, 0, 20, 10, z, 60));
    } else {
      s.contours.push_back(test::ellipse(-11, 0, 8, 8, z, 40));
      s.contours.push_back(test::ellipse(11, 0, 8, 8, z, 40));
    }
    if (k == 2) s.contours.push_back(test::ellipse(0, 30, 6, 4, z, 30, "island"));
    up.slices.push_back(std::move(s));
  }
  SerialSectionReport r2;
  const Mesh m2 = build(up, &r2);
  test::check_valid_surface(m2, 2);
  // The island's medial axis points, towards slices 1 and 3.
  CHECK(r2.medial_points >= 2);
  REQUIRE(r2.notes.size() == 2);
  CHECK_THAT(r2.notes[0], Catch::Contains("'island'") && Catch::Contains("no counterpart"));
  CHECK(test::missing_contour_points(up, m2) == 0);
}

TEST_CASE("a hole that opens and closes, and a through hole", "[meshing][serial_sections]") {
  ContourStack st;
  for (int k = 0; k < 6; ++k) {
    const double z = 5.0 * k;
    ContourSlice s = test::axial_slice(k, z);
    s.contours.push_back(test::ellipse(0, 0, 20, 15, z, 64));
    if (k >= 1 && k <= 4)
      s.contours.push_back(test::ellipse(2, 0, 8, 6, z, 32, "lv_endo", 0, nullptr, true));
    st.slices.push_back(std::move(s));
  }
  SerialSectionReport rep;
  const Mesh m = build(st, &rep);
  // The closed hole is a cavity: an outer surface and an inner one.
  test::check_valid_surface(m, 2);
  CHECK(rep.medial_points >= 2);  // the hole's medial axis, on slices 0 and 5
  CHECK(test::missing_contour_points(st, m) == 0);
  const double outer = stack_volume_mm3(st);
  CHECK(enclosed_volume_mm3(m) < M_PI * 20 * 15 * 30);
  CHECK(enclosed_volume_mm3(m) == Approx(outer).epsilon(0.05));

  ContourStack tube;
  for (int k = 0; k < 5; ++k) {
    const double z = 5.0 * k;
    ContourSlice s = test::axial_slice(k, z);
    s.contours.push_back(test::ellipse(0, 0, 20, 15, z, 64));
    s.contours.push_back(test::ellipse(1.0 * k, 0, 8, 6, z, 32));  // orientation does not matter
    tube.slices.push_back(std::move(s));
  }
  const Mesh t = build(tube);
  test::check_valid_surface(t, 1);
  const meshing::Topology topo = meshing::analyse_topology(t);
  // Genus 1: V - E + F = 0.
  const long e = long(3 * t.triangles.size() / 2);
  CHECK(long(t.vertices.size()) - e + long(t.triangles.size()) == 0);
  CHECK(topo.components == 1);
}

TEST_CASE("partial-volume end caps from the contours' fill and beyond-volume estimates",
          "[meshing][serial_sections]") {
  // A cylinder of 6 slices 5 mm apart; the 48-gon's area A. Method of disks: 6 A 5.
  const double area = 0.5 * 48 * 100 * std::sin(2 * M_PI / 48);
  ContourStack st = cylinder(6, 48);
  SerialSectionOptions o;
  o.end_thickness_mm = 3;  // the fallback
  SECTION("no estimates: the fixed end thickness at both ends") {
    SerialSectionReport rep;
    const Mesh m = serial_section_surface(st, o, &rep);
    CHECK(rep.end_thickness_mm[0] == 3);
    CHECK(rep.end_thickness_mm[1] == 3);
    CHECK(enclosed_volume_mm3(m) == Approx(area * (25 + 6)).epsilon(1e-9));
  }
  for (auto& sl : st.slices) sl.contours[0].fill_fraction = 1;
  SECTION("full end slabs, nothing beyond: half the spacing (the method of disks)") {
    SerialSectionReport rep;
    const Mesh m = serial_section_surface(st, o, &rep);
    test::check_valid_surface(m);
    CHECK(rep.end_thickness_mm[0] == Approx(2.5));
    CHECK(rep.end_thickness_mm[1] == Approx(2.5));
    CHECK(enclosed_volume_mm3(m) == Approx(area * 30).epsilon(1e-9));
  }
  SECTION("a 3/4-filled first slab, a last slab with 40 % of a full slab beyond it") {
    st.slices.front().contours[0].fill_fraction = 0.75;
    st.slices.back().contours[0].partial_volume_above_mm3 = 0.4 * area * 5;
    st.slices.back().contours[0].partial_volume_below_mm3 = 1e6;  // the other side: unused
    SerialSectionReport rep;
    const Mesh m = serial_section_surface(st, o, &rep);
    test::check_valid_surface(m);
    CHECK(test::missing_contour_points(st, m) == 0);
    CHECK(rep.end_thickness_mm[0] == Approx(0.25 * 5));
    CHECK(rep.end_thickness_mm[1] == Approx(2.5 + 2));
    // 5 full slabs less the missing quarter of the first, plus 0.4 of a slab beyond the last.
    CHECK(enclosed_volume_mm3(m) == Approx(area * 5 * (6 - 0.25 + 0.4)).epsilon(1e-9));
  }
  SECTION("a slice normal against the stack's order swaps below and above") {
    for (auto& sl : st.slices) sl.normal = {0, 0, -1};
    st.slices.front().contours[0].partial_volume_above_mm3 = area;  // beyond the lowest slice
    SerialSectionReport rep;
    serial_section_surface(st, o, &rep);
    // Heights run along the slices' normal (-z) now: slice 0 (z = 0) is the last slice, and its
    // value "above" (along its normal, towards z < 0) lies beyond that end.
    const double low = rep.end_thickness_mm[0], high = rep.end_thickness_mm[1];
    CHECK(std::max(low, high) == Approx(2.5 + 1));
    CHECK(std::min(low, high) == Approx(2.5));
  }
  SECTION("an end slab filled less than half: a flat cap at the least extrusion") {
    st.slices.back().contours[0].fill_fraction = 0.2;
    SerialSectionReport rep;
    const Mesh m = serial_section_surface(st, o, &rep);
    test::check_valid_surface(m);
    CHECK(rep.end_thickness_mm[1] == Approx(o.min_end_fraction * 5));
  }
  SECTION("end_caps fixed ignores the estimates") {
    st.slices.front().contours[0].fill_fraction = 0.75;
    o.end_caps = EndCaps::Fixed;
    SerialSectionReport rep;
    serial_section_surface(st, o, &rep);
    CHECK(rep.end_thickness_mm[0] == 3);
    CHECK(rep.end_thickness_mm[1] == 3);
  }
}

TEST_CASE("a one-slice stack becomes a capped prism", "[meshing][serial_sections]") {
  ContourStack st;
  ContourSlice s = test::axial_slice(0, 3);
  s.contours.push_back(test::ellipse(0, 0, 10, 6, 3, 40));
  st.slices.push_back(s);
  const Mesh m = build(st, nullptr, 2.0);
  test::check_valid_surface(m);
  CHECK(test::missing_contour_points(st, m) == 0);
  const double area = 0.5 * 40 * 10 * 6 * std::sin(2 * M_PI / 40);
  CHECK(enclosed_volume_mm3(m) == Approx(area * 4).epsilon(1e-9));
  CHECK_THROWS_WITH(build(st),
                    Catch::Contains("one-slice stack") && Catch::Contains("end_thickness"));
}

TEST_CASE("slices with very different point counts", "[meshing][serial_sections]") {
  ContourStack st;
  const int counts[] = {200, 6, 90, 12, 300, 8};
  for (int k = 0; k < 6; ++k) {
    const double z = 7.0 * k;
    ContourSlice s = test::axial_slice(k, z);
    s.contours.push_back(test::ellipse(0.5 * k, 0, 15 + k, 11, z, counts[k]));
    st.slices.push_back(std::move(s));
  }
  SerialSectionReport rep;
  const Mesh m = build(st, &rep);
  test::check_valid_surface(m);
  CHECK(test::missing_contour_points(st, m) == 0);
  std::printf(
      "serial sections, point counts 200/6/90/12/300/8: %zu triangles, %zu points added "
      "on contour edges\n",
      m.triangles.size(), rep.conforming_points);
}

TEST_CASE("non-convex, shifted and several contours per slice", "[meshing][serial_sections]") {
  // A C shape that rotates and thickens from slice to slice, beside a separate tube: two
  // components. (The rims' radii change: two equal coaxial circles are cospherical, a
  // degenerate case the tetrahedrisation resolves arbitrarily.)
  ContourStack st;
  for (int k = 0; k < 7; ++k) {
    const double z = 4.0 * k, rot = 0.15 * k;
    ContourSlice s = test::axial_slice(k, z);
    Contour c;
    c.label = "c";
    // A thick arc of 300 degrees: outer rim out, inner rim back.
    for (int i = 0; i <= 40; ++i) {
      const double t = rot + 5.2 * i / 40;
      c.samples.push_back({(20 - 0.3 * k) * std::cos(t), (20 - 0.3 * k) * std::sin(t), z});
    }
    for (int i = 40; i >= 0; --i) {
      const double t = rot + 5.2 * i / 40;
      c.samples.push_back({(12 + 0.4 * k) * std::cos(t), (12 + 0.4 * k) * std::sin(t), z});
    }
    s.contours.push_back(c);
    s.contours.push_back(test::ellipse(40 + k, 0, 5, 5, z, 24, "tube"));
    st.slices.push_back(std::move(s));
  }
  const Mesh m = build(st);
  test::check_valid_surface(m, 2);
  CHECK(test::missing_contour_points(st, m) == 0);
}

TEST_CASE("meshing.SerialSectionSurface node: stamps the phase, reports, clear errors",
          "[meshing][serial_sections][node]") {
  ContourStack st = cylinder(4, 32);
  st.phase_index = 3;
  st.phase_count = 20;
  st.trigger_time_ms = 123;
  st.slices[1].contours.push_back(test::ellipse(0, 0, 2, 2, 5, 8, "bad"));
  st.slices[1].contours.back().flagged = true;
  auto h = test::make_node("meshing.SerialSectionSurface", json{{"nominal_interval", 857.0}});
  h.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(st));
  h.node->process(*h.ctx);
  const auto out = h.ctx->out<Mesh>("mesh");
  REQUIRE(out.size() == 1);
  CHECK(out[0]->phase_index == 3);
  CHECK(out[0]->phase_count == 20);
  CHECK(out[0]->trigger_time_ms == 123);
  CHECK(out[0]->nominal_interval_ms == 857.0);  // the param, over the contours' own
  test::check_valid_surface(*out[0]);
  REQUIRE(h.ctx->warnings.size() == 1);
  {
    // With no param: the RR interval the contours carry from the volume (DICOM's
    // NominalInterval), not 0.
    ContourStack rr = cylinder(4, 32);
    rr.nominal_interval_ms = 968;
    auto d = test::make_node("meshing.SerialSectionSurface");
    d.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(rr));
    d.node->process(*d.ctx);
    CHECK(d.ctx->out<Mesh>("mesh").at(0)->nominal_interval_ms == 968.0);
    st.nominal_interval_ms = 968;
    auto e = test::make_node("meshing.SerialSectionSurface", json{{"nominal_interval", 857.0}});
    e.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(st));
    e.node->process(*e.ctx);
    CHECK(e.ctx->out<Mesh>("mesh").at(0)->nominal_interval_ms == 857.0);
  }
  CHECK_THAT(h.ctx->warnings[0],
             Catch::Contains("slice 1 contour 1 ('bad')") && Catch::Contains("flagged"));

  ContourStack same = cylinder(3, 16);
  same.slices[2].origin = same.slices[1].origin;
  for (auto& p : same.slices[2].contours[0].samples) p.z = same.slices[1].origin.z;
  h.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(same));
  CHECK_THROWS_WITH(h.node->process(*h.ctx), Catch::Contains("phase 0 of 1") &&
                                                 Catch::Contains("slices 1 and 2") &&
                                                 Catch::Contains("same plane"));
  ContourStack off = cylinder(3, 16);
  off.slices[0].contours[0].samples[4].z += 0.5;
  h.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(off));
  CHECK_THROWS_WITH(h.node->process(*h.ctx), Catch::Contains("slice 0 contour 0") &&
                                                 Catch::Contains("point 4") &&
                                                 Catch::Contains("off the slice plane"));
  h.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>());
  CHECK_THROWS_WITH(h.node->process(*h.ctx), Catch::Contains("no slice"));
}
