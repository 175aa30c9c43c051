// tests/nodes/meshing/contour_filter_test.cpp — meshing.ContourGaussianFilter (Algorithm 1 of the
// paper): volume and area preservation to 1e-9 on a noisy ellipse stack, the shrinkage without
// preservation, the mean distance to the true ellipse falling with iterations, points staying on
// their slice, what happens at the first/last slice and next to a slice without a contour, and
// the node's errors.
#include "nodes/meshing/contour_filter.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <random>

#include "contour_stacks.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::meshing;

namespace {

constexpr double kA = 24, kB = 16, kDz = 8;

/// An elliptic cylinder (a = 24, b = 16 mm) of 10 slices, 8 mm apart, radial noise 4 %.
ContourStack noisy_cylinder(std::uint64_t seed = 7, double noise = 0.04) {
  std::mt19937_64 rng(seed);
  ContourStack st;
  for (int k = 0; k < 10; ++k) {
    ContourSlice s = test::axial_slice(k, k * kDz);
    s.contours.push_back(test::ellipse(0, 0, kA, kB, k * kDz, 72, "lv_endo", noise, &rng));
    st.slices.push_back(std::move(s));
  }
  return st;
}

/// Half an ellipsoid's worth of sections (semi-axes 24, 16, 40 mm), 9 slices: a convex
/// profile, which Gaussian smoothing shrinks.
ContourStack ellipsoid_stack() {
  ContourStack st;
  for (int k = 0; k < 9; ++k) {
    const double z = -32 + k * kDz, f = std::sqrt(1 - (z / 40) * (z / 40));
    ContourSlice s = test::axial_slice(k, z);
    s.contours.push_back(test::ellipse(0, 0, kA * f, kB * f, z, 72));
    st.slices.push_back(std::move(s));
  }
  return st;
}

double mean_distance_to_ellipse(const ContourStack& st) {
  double sum = 0;
  std::size_t n = 0;
  for (const auto& sl : st.slices)
    for (const auto& c : sl.contours)
      for (const auto& p : c.samples) sum += test::ellipse_distance(kA, kB, p.x, p.y), ++n;
  return sum / n;
}

double rel(double a, double b) {
  return std::abs(a / b - 1);
}

}  // namespace

TEST_CASE("contour filter keeps the stack volume to 1e-9 after any number of passes",
          "[meshing][contour_filter]") {
  const ContourStack in = noisy_cylinder();
  const double v0 = stack_volume_mm3(in);
  for (int it : {1, 2, 3, 4, 8, 20}) {
    ContourFilterOptions o;
    o.iterations = it;
    ContourFilterReport rep;
    const ContourStack out = gaussian_contour_filter(in, o, &rep);
    INFO(it << " passes");
    CHECK(rel(stack_volume_mm3(out), v0) <= 1e-9);
    CHECK(rel(rep.volume_after_mm3, v0) <= 1e-9);
    REQUIRE(rep.beta.size() == std::size_t(it));
    CHECK(rep.beta[0] > 1);  // the pass shrank it, beta brought it back
    // Interior slices moved, end slices did not.
    CHECK(rep.moved_points == std::size_t(it) * 8 * 72);
    CHECK(rep.fixed_points == std::size_t(it) * 2 * 72);
    // Every point stays on its slice.
    for (const auto& sl : out.slices)
      for (const auto& p : sl.contours[0].samples) CHECK(std::abs(p.z - sl.origin.z) <= 1e-12);
  }
}

TEST_CASE("per-contour mode keeps every contour's area to 1e-9", "[meshing][contour_filter]") {
  const ContourStack in = noisy_cylinder(11);
  const PlaneFrame f = stack_frame(in);
  ContourFilterOptions o;
  o.iterations = 4;
  o.volume = VolumeMode::PerContour;
  const ContourStack out = gaussian_contour_filter(in, o);
  for (std::size_t k = 0; k < in.slices.size(); ++k) {
    const double a0 = std::abs(polygon_area(in.slices[k].contours[0].samples, f));
    const double a1 = std::abs(polygon_area(out.slices[k].contours[0].samples, f));
    INFO("slice " << k);
    CHECK(rel(a1, a0) <= 1e-9);
    // Scaled about its own centroid: the centroid stays where the smoothing put it, close to
    // the axis (no drift).
    const Vec3 c = polygon_centroid(out.slices[k].contours[0].samples, f, out.slices[k].origin);
    CHECK(std::hypot(c.x, c.y) < 1.0);
  }
  CHECK(rel(stack_volume_mm3(out), stack_volume_mm3(in)) <= 1e-9);
}

TEST_CASE("without volume preservation the filter shrinks a convex stack",
          "[meshing][contour_filter]") {
  const ContourStack in = ellipsoid_stack();
  const double v0 = stack_volume_mm3(in);
  double prev = v0;
  for (int it = 1; it <= 4; ++it) {
    ContourFilterOptions o;
    o.iterations = it;
    o.volume = VolumeMode::None;
    const double v = stack_volume_mm3(gaussian_contour_filter(in, o));
    std::printf(
        "contour filter, no preservation, ellipsoid stack: %d pass(es) volume %.4f of "
        "the original\n",
        it, v / v0);
    CHECK(v < prev);
    prev = v;
  }
  CHECK(prev / v0 < 0.99);
  ContourFilterOptions keep;
  keep.iterations = 4;
  CHECK(rel(stack_volume_mm3(gaussian_contour_filter(in, keep)), v0) <= 1e-9);
}

TEST_CASE("mean distance to the true ellipse falls with the number of passes",
          "[meshing][contour_filter]") {
  const ContourStack in = noisy_cylinder(3, 0.05);
  double prev = mean_distance_to_ellipse(in);
  std::printf("contour filter, noisy elliptic cylinder: mean distance to the true ellipse %.3f mm",
              prev);
  for (int it = 1; it <= 4; ++it) {
    ContourFilterOptions o;
    o.iterations = it;
    const double d = mean_distance_to_ellipse(gaussian_contour_filter(in, o));
    std::printf(", %d: %.3f", it, d);
    CHECK(d < prev);
    prev = d;
  }
  std::printf(" mm\n");
  CHECK(prev < 0.75 * mean_distance_to_ellipse(in));
}

TEST_CASE("first and last slices and slices next to a missing one do not move",
          "[meshing][contour_filter]") {
  ContourStack in = noisy_cylinder(5);
  // Slice 6 disappears (a gap) and slice 3 holds a contour of another label only.
  in.slices.erase(in.slices.begin() + 6);
  in.slices[3].contours[0].label = "rv_endo";
  ContourFilterOptions o;
  o.iterations = 3;
  o.volume = VolumeMode::None;
  const ContourStack out = gaussian_contour_filter(in, o);
  auto same = [&](std::size_t i) {
    return out.slices[i].contours[0].samples == in.slices[i].contours[0].samples;
  };
  // Positions in the vector: slice indices 0 1 2 3 4 5 7 8 9.
  CHECK(same(0));        // first slice
  CHECK(same(8));        // last slice
  CHECK(same(2));        // slice 2: its upper neighbour holds no lv_endo
  CHECK(same(3));        // slice 3 (rv_endo): no rv_endo neighbour
  CHECK(same(4));        // slice 4: its lower neighbour holds no lv_endo
  CHECK(same(5));        // slice 5: slice 6 is missing
  CHECK(same(6));        // slice 7: slice 6 is missing
  CHECK_FALSE(same(1));  // slice 1 has both neighbours
  CHECK_FALSE(same(7));  // slice 8 has both neighbours
  // With match_labels off, slice 3 snaps to the lv_endo neighbours.
  o.match_labels = false;
  const ContourStack any = gaussian_contour_filter(in, o);
  CHECK(any.slices[3].contours[0].samples != in.slices[3].contours[0].samples);
  // Flagged contours are left alone and are not neighbours.
  ContourStack fl = noisy_cylinder(5);
  fl.slices[4].contours[0].flagged = true;
  o.match_labels = true;
  const ContourStack fo = gaussian_contour_filter(fl, o);
  CHECK(fo.slices[4].contours[0].samples == fl.slices[4].contours[0].samples);
  CHECK(fo.slices[3].contours[0].samples == fl.slices[3].contours[0].samples);
  CHECK(fo.slices[5].contours[0].samples == fl.slices[5].contours[0].samples);
}

TEST_CASE("control points are filtered and scaled with the samples", "[meshing][contour_filter]") {
  ContourStack in = noisy_cylinder(9);
  for (auto& sl : in.slices) {
    auto& c = sl.contours[0];
    for (std::size_t i = 0; i < c.samples.size(); i += 6) c.control_points.push_back(c.samples[i]);
  }
  ContourFilterOptions o;
  o.iterations = 2;
  const ContourStack out = gaussian_contour_filter(in, o);
  for (std::size_t k = 0; k < in.slices.size(); ++k) {
    const auto& c = out.slices[k].contours[0];
    REQUIRE(c.control_points.size() == 12);
    for (const auto& p : c.control_points) CHECK(std::abs(p.z - in.slices[k].origin.z) < 1e-12);
  }
  CHECK(out.slices[4].contours[0].control_points != in.slices[4].contours[0].control_points);
  // A contour with control points only is filtered on them.
  ContourStack cp;
  for (const auto& sl : in.slices) {
    ContourSlice s = sl;
    s.contours[0].samples.clear();
    cp.slices.push_back(s);
  }
  const double v0 = stack_volume_mm3(cp);
  const ContourStack cpo = gaussian_contour_filter(cp, o);
  CHECK(rel(stack_volume_mm3(cpo), v0) <= 1e-9);
  CHECK(cpo.slices[4].contours[0].control_points != cp.slices[4].contours[0].control_points);
}

TEST_CASE("meshing.ContourGaussianFilter node: params, report and errors",
          "[meshing][contour_filter][node]") {
  auto h = test::make_node("meshing.ContourGaussianFilter", json{{"iterations", 4}});
  const auto in = std::make_shared<const ContourStack>(noisy_cylinder());
  h.ctx->set<ContourStack>("contours", in);
  h.node->process(*h.ctx);
  const auto out = h.ctx->out<ContourStack>("contours");
  REQUIRE(out.size() == 1);
  CHECK(rel(stack_volume_mm3(*out[0]), stack_volume_mm3(*in)) <= 1e-9);
  REQUIRE(!h.ctx->infos.empty());
  CHECK(h.ctx->infos[0].find("4 pass(es)") != std::string::npos);

  auto off = test::make_node("meshing.ContourGaussianFilter",
                             json{{"iterations", 4}, {"preserve_volume", false}});
  off.ctx->set<ContourStack>("contours", in);
  off.node->process(*off.ctx);
  CHECK(stack_volume_mm3(*off.ctx->out<ContourStack>("contours")[0]) < stack_volume_mm3(*in));

  // Slices that are not parallel: the error names the slice and both normals.
  ContourStack bad = noisy_cylinder();
  bad.slices[2].normal = {0, 1, 0};
  auto b = test::make_node("meshing.ContourGaussianFilter", json::object());
  b.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(bad));
  CHECK_THROWS_WITH(b.node->process(*b.ctx),
                    Catch::Contains("slice 2") && Catch::Contains("not parallel"));
  // A contour with two points.
  ContourStack two = noisy_cylinder();
  two.slices[1].contours[0].samples.resize(2);
  b.ctx->set<ContourStack>("contours", std::make_shared<const ContourStack>(two));
  CHECK_THROWS_WITH(b.node->process(*b.ctx),
                    Catch::Contains("slice 1 contour 0") && Catch::Contains("at least 3"));
}
