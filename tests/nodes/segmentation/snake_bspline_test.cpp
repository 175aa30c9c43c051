// tests/nodes/segmentation/snake_bspline_test.cpp — the B-spline snake library: curve, Green's
// theorem integrals, exact gradients, convergence on noisy inhomogeneous ellipses, coupled snakes
// (endocardium inside epicardium, two chambers apart) and the flags.
#include <catch2/catch.hpp>
#include <chrono>

#include "nodes/segmentation/bspline_snake.hpp"
#include "snake_synthetic.hpp"
#include "support/test_support.hpp"

using namespace cathflow::snake;
using cathflow::snake::test::Ellipse;

namespace {
std::vector<Point2> circle(double cx, double cy, double r, int n) {
  std::vector<Point2> p;
  for (int i = 0; i < n; ++i)
    p.push_back({cx + r * std::cos(2 * M_PI * i / n), cy + r * std::sin(2 * M_PI * i / n)});
  return p;
}
}  // namespace

TEST_CASE("closed B-spline fit reproduces a circle and orients it counter-clockwise", "[snake]") {
  std::vector<Point2> cw = circle(50, 40, 20, 200);
  std::reverse(cw.begin(), cw.end());
  const ClosedBSpline s = ClosedBSpline::fit(cw, 12);
  REQUIRE(s.size() == 12);
  const auto samples = s.sample(20);
  CHECK(signed_area(samples) > 0);
  double worst = 0;
  for (const auto& p : samples)
    worst = std::max(worst, std::abs(std::hypot(p.x - 50, p.y - 40) - 20));
  CHECK(worst < 0.02);
  CHECK(signed_area(samples) == Approx(M_PI * 400).epsilon(1e-3));
  CHECK_THROWS_WITH(ClosedBSpline::fit({{0, 0}, {1, 1}}, 8), Catch::Contains("at least 3 points"));
}

TEST_CASE("geometry helpers: self-intersection, inside test, resampling", "[snake]") {
  const std::vector<Point2> figure8{{0, 0}, {10, 10}, {10, 0}, {0, 10}};
  CHECK(self_intersects(figure8));
  CHECK_FALSE(self_intersects(circle(0, 0, 5, 50)));
  CHECK(inside_polygon(circle(0, 0, 5, 50), {1, 1}));
  CHECK_FALSE(inside_polygon(circle(0, 0, 5, 50), {5, 5}));
  CHECK(perimeter(resample_closed(circle(0, 0, 5, 500), 37)) == Approx(2 * M_PI * 5).epsilon(0.01));
  const auto shrunk = scale_about_centroid(circle(3, 4, 10, 100), 0.8);
  CHECK(signed_area(shrunk) == Approx(0.64 * signed_area(circle(3, 4, 10, 100))));
}

TEST_CASE("region integrals by Green's theorem match the pixel sums", "[snake]") {
  // A random-ish image; the inside mean from the line integral equals the supersampled area mean.
  ImageF raw;
  raw.width = 80;
  raw.height = 70;
  for (int j = 0; j < raw.height; ++j)
    for (int i = 0; i < raw.width; ++i)
      raw.pixels.push_back(
          static_cast<float>(std::sin(i * 0.2) + std::cos(j * 0.13) + 0.01 * i * j));
  SnakeImageOptions io;
  io.levels = 1;
  io.sigma_px = 0;
  const SnakeImage im = SnakeImage::build(raw, io);
  const ClosedBSpline s = ClosedBSpline::fit(circle(40, 33, 18, 200), 16);
  SnakeWeights w;
  w.flux = w.regularity = w.constraint = 0;
  const EnergyTerms e = snake_energy(im.level(0), raw.width, raw.height, s.control_points(), 1, w,
                                     10, {}, 0, 0, nullptr);
  const auto poly = s.sample(40);
  double sum = 0, n = 0;
  for (int j = 0; j < raw.height; ++j)
    for (int i = 0; i < raw.width; ++i)
      for (int sj = 0; sj < 8; ++sj)
        for (int si = 0; si < 8; ++si) {
          const double x = i - 0.5 + (si + 0.5) / 8, y = j - 0.5 + (sj + 0.5) / 8;
          if (inside_polygon(poly, {x, y})) sum += im.level(0).image.at(i, j), n += 1;
        }
  CHECK(e.area == Approx(n / 64).epsilon(2e-3));
  CHECK(e.mu_in == Approx(sum / n).epsilon(2e-3));
}

TEST_CASE("the energy gradient is exact (finite differences)", "[snake]") {
  const Ellipse el;
  const ImageF raw = cathflow::snake::test::synthetic_slice(el);
  const SnakeImage im = SnakeImage::build(raw);
  const ImageF sdf = signed_distance_map(el.polygon(100, 1.3), raw.width, raw.height);
  std::vector<ConstraintMap> maps{{&sdf, 1.0}};
  SnakeWeights w;
  w.regularity = 0.5;
  w.constraint = 3;
  const auto cp = ClosedBSpline::fit(el.polygon(100, 1.25), 10).control_points();
  for (int level = 0; level < im.levels(); ++level) {
    std::vector<Point2> g;
    const double e0 =
        snake_energy(im.level(level), raw.width, raw.height, cp, 1, w, 10, maps, 0, 0, &g).total;
    REQUIRE(std::isfinite(e0));
    double worst = 0, scale = 0;
    for (std::size_t k = 0; k < cp.size(); ++k)
      for (int c = 0; c < 2; ++c) {
        const double h = 1e-5;
        auto p = cp, q = cp;
        (c ? p[k].y : p[k].x) += h;
        (c ? q[k].y : q[k].x) -= h;
        const double fd =
            (snake_energy(im.level(level), raw.width, raw.height, p, 1, w, 10, maps, 0, 0, nullptr)
                 .total -
             snake_energy(im.level(level), raw.width, raw.height, q, 1, w, 10, maps, 0, 0, nullptr)
                 .total) /
            (2 * h);
        const double an = c ? g[k].y : g[k].x;
        worst = std::max(worst, std::abs(fd - an));
        scale = std::max(scale, std::abs(an));
      }
    INFO("level " << level << " worst " << worst << " scale " << scale);
    CHECK(worst < 1e-3 * scale);
  }
}

TEST_CASE("a snake converges on a noisy, inhomogeneous ellipse from a small circle", "[snake]") {
  for (unsigned seed : {1u, 2u, 3u}) {
    Ellipse el;
    el.angle = 0.3 * seed;
    cathflow::snake::test::SyntheticOptions so;
    so.seed = seed;
    const ImageF raw = cathflow::snake::test::synthetic_slice(el, so);
    const SnakeImage im = SnakeImage::build(raw);
    SnakeSpec spec;
    spec.label = "lv_endo";
    spec.polarity = Polarity::Bright;  // from deep inside, the initial band sees only blood
    spec.control_points = ClosedBSpline::fit(circle(el.cx, el.cy, 7, 64), 12).control_points();
    const auto t0 = std::chrono::steady_clock::now();
    const auto res = evolve_snakes(im, {spec});
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    REQUIRE(res.size() == 1);
    const SnakeResult& r = res[0];
    const double d = cathflow::snake::test::dice(
        r.samples, [&](double x, double y) { return el.inside(x, y); }, raw.width, raw.height);
    const double mcd = cathflow::snake::test::mean_contour_distance(r.samples, el.polygon(400));
    INFO("seed " << seed << ": dice " << d << " mcd " << mcd << " px, iterations " << r.iterations
                 << ", " << ms << " ms, note '" << r.note << "'");
    CHECK(r.converged);
    CHECK_FALSE(r.flagged());
    CHECK(r.sign == 1);
    CHECK(d >= 0.97);
    CHECK(mcd <= 0.5);
  }
}

TEST_CASE("automatic polarity from a contour near the boundary", "[snake]") {
  const Ellipse el;
  const ImageF raw = cathflow::snake::test::synthetic_slice(el);
  const SnakeImage im = SnakeImage::build(raw);
  SnakeSpec bright;
  bright.control_points = ClosedBSpline::fit(el.polygon(64, 0.85), 12).control_points();
  CHECK(evolve_snakes(im, {bright})[0].sign == 1);
  // The ring is darker than its surroundings: from a contour near its outer edge it is a dark
  // object.
  SnakeSpec dark;
  Ellipse ring = el;
  ring.a += 6.5, ring.b += 6.5;
  dark.control_points = ClosedBSpline::fit(ring.polygon(64), 12).control_points();
  SnakeOptions o;
  o.max_iterations = 0;
  // Inside that contour the blood is bright, so take the ring as the object: an inner snake.
  SnakeSpec endo;
  endo.polarity = Polarity::Bright;
  endo.control_points = ClosedBSpline::fit(el.polygon(64), 12).control_points();
  dark.inside_of = -1;
  endo.inside_of = 1;
  CHECK(evolve_snakes(im, {endo, dark}, o)[1].sign == -1);
}

TEST_CASE("endocardium stays inside epicardium and both find their edges", "[snake]") {
  Ellipse el;
  cathflow::snake::test::SyntheticOptions so;
  so.ring_width = 7;
  const ImageF raw = cathflow::snake::test::synthetic_slice(el, so);
  const SnakeImage im = SnakeImage::build(raw);
  SnakeSpec endo, epi;
  endo.label = "lv_endo";
  endo.polarity = Polarity::Bright;
  endo.inside_of = 1;
  endo.control_points = ClosedBSpline::fit(el.polygon(64, 0.5), 12).control_points();
  epi.label = "lv_epi";
  epi.polarity = Polarity::Dark;
  Ellipse outer = el;
  outer.a += so.ring_width, outer.b += so.ring_width;
  // Start the epicardium 2 px inside the truth: it must push outwards, the endo must not leak.
  Ellipse start = el;
  start.a += so.ring_width - 2, start.b += so.ring_width - 2;
  epi.control_points = ClosedBSpline::fit(start.polygon(64), 16).control_points();
  const auto res = evolve_snakes(im, {endo, epi});
  const double d_endo = cathflow::snake::test::dice(
      res[0].samples, [&](double x, double y) { return el.inside(x, y); }, raw.width, raw.height);
  const double d_epi = cathflow::snake::test::dice(
      res[1].samples, [&](double x, double y) { return outer.inside(x, y); }, raw.width,
      raw.height);
  INFO("endo dice " << d_endo << " epi dice " << d_epi << " notes '" << res[0].note << "' '"
                    << res[1].note << "'");
  CHECK(d_endo >= 0.97);
  CHECK(d_epi >= 0.97);
  for (const auto& p : res[0].samples) CHECK(inside_polygon(res[1].samples, p));
}

TEST_CASE("two chambers side by side do not overlap", "[snake]") {
  // Two bright blobs touching through a thin dark wall; each snake starts too big, overlapping
  // the other blob, and the non-overlap constraint plus the image must separate them.
  ImageF raw;
  raw.width = 120;
  raw.height = 80;
  Ellipse a, b;
  a.cx = 42, a.cy = 40, a.a = 18, a.b = 14, a.angle = 0;
  b.cx = 79, b.cy = 40, b.a = 17, b.b = 13, b.angle = 0;
  std::mt19937 rng(3);
  std::normal_distribution<double> nd(0, 0.03);
  for (int j = 0; j < raw.height; ++j)
    for (int i = 0; i < raw.width; ++i)
      raw.pixels.push_back(
          static_cast<float>((a.inside(i, j) || b.inside(i, j) ? 0.7 : 0.3) + nd(rng)));
  const SnakeImage im = SnakeImage::build(raw);
  SnakeSpec sa, sb;
  sa.polarity = sb.polarity = Polarity::Bright;
  sa.control_points = ClosedBSpline::fit(circle(a.cx, a.cy, 8, 64), 12).control_points();
  sb.control_points = ClosedBSpline::fit(circle(b.cx, b.cy, 8, 64), 12).control_points();
  sa.outside_of = {1};
  sb.outside_of = {0};
  const auto res = evolve_snakes(im, {sa, sb});
  int overlap = 0;
  for (const auto& p : res[0].samples) overlap += inside_polygon(res[1].samples, p);
  for (const auto& p : res[1].samples) overlap += inside_polygon(res[0].samples, p);
  CHECK(overlap == 0);
  CHECK(cathflow::snake::test::dice(
            res[0].samples, [&](double x, double y) { return a.inside(x, y); }, raw.width,
            raw.height) >= 0.95);
  CHECK(cathflow::snake::test::dice(
            res[1].samples, [&](double x, double y) { return b.inside(x, y); }, raw.width,
            raw.height) >= 0.95);
}

TEST_CASE("snakes that collapse, leave the image or self-intersect are flagged", "[snake]") {
  const Ellipse el;
  const ImageF raw = cathflow::snake::test::synthetic_slice(el);
  const SnakeImage im = SnakeImage::build(raw);
  SnakeOptions frozen;
  frozen.max_iterations = 0;
  SnakeSpec out;
  out.control_points = ClosedBSpline::fit(circle(120, 60, 15, 64), 12).control_points();
  const auto r1 = evolve_snakes(im, {out}, frozen)[0];
  CHECK(r1.left_image);
  CHECK(r1.flagged());
  CHECK_THAT(r1.note, Catch::Contains("left the image"));
  SnakeSpec eight;
  eight.control_points = {{40, 40}, {60, 60}, {80, 80}, {80, 60}, {60, 60}, {40, 80}};
  const auto r2 = evolve_snakes(im, {eight}, frozen)[0];
  CHECK(r2.self_intersecting);
  // A "dark object" snake inside the bright blood has nothing to hold on to and shrinks away.
  SnakeSpec wrong;
  wrong.polarity = Polarity::Dark;
  wrong.control_points = ClosedBSpline::fit(circle(el.cx, el.cy, 5, 64), 8).control_points();
  SnakeOptions o;
  o.weights.flux = 0;
  o.min_area_px = 30;
  const auto r3 = evolve_snakes(im, {wrong}, o)[0];
  INFO("area " << r3.area_px << " note " << r3.note);
  CHECK(r3.collapsed);
  CHECK_THROWS_WITH(evolve_snakes(im, {SnakeSpec{}}), Catch::Contains("at least 3 control points"));
  SnakeSpec self = out;
  self.inside_of = 0;
  CHECK_THROWS_WITH(evolve_snakes(im, {self}), Catch::Contains("inside_of"));
}
