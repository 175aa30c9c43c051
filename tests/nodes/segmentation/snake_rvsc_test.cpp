// tests/nodes/segmentation/snake_rvsc_test.cpp — the snakes on real cine MRI: RV Segmentation
// Challenge patient 09 with expert RV endocardial contours. From the expert contour of image 0020
// shrunk by 20 % about its centroid, the converged snake must reach Dice >= 0.85; from the 0022
// (ED) result, propagation to 0023 (ES) must reach Dice >= 0.80 (with the propagation's
// init_shrink, as segmentation.SnakePropagation does it).
#include "snake_rvsc.hpp"

#include <catch2/catch.hpp>

#include "nodes/segmentation/snake_propagation.hpp"
#include "snake_synthetic.hpp"
#include "support/test_support.hpp"

using namespace cathflow::snake;

namespace {
double dice_vs(const std::vector<Point2>& snake, const std::vector<Point2>& expert,
               const ImageF& im) {
  return test::dice_polygons(snake, expert, im.width, im.height);
}
}  // namespace

TEST_CASE("RVSC p09: RV endocardium from the shrunk expert contour of 0020", "[snake][real]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/rvsc-p09");
  const auto im = test::read_rvsc_dicom(dir / "P09dicom/P09-0020.dcm");
  REQUIRE(im.image.width == 216);
  REQUIRE(im.image.height == 256);
  CHECK(im.pixel_mm == Approx(0.7014).epsilon(1e-3));
  const auto expert =
      test::read_rvsc_contour(dir / "P09contours-manual/P09-0020-icontour-manual.txt");
  // The README's oracle: the expert contour's area.
  CHECK(std::abs(signed_area(expert)) * im.pixel_mm * im.pixel_mm == Approx(3496).epsilon(0.01));
  const auto start = scale_about_centroid(expert, 0.8);
  const SnakeResult r = test::rvsc_snake(im, start);
  const double d0 = dice_vs(start, expert, im.image), d = dice_vs(r.samples, expert, im.image);
  INFO("start Dice " << d0 << ", converged Dice " << d << ", " << r.iterations
                     << " iterations, note '" << r.note << "'");
  CHECK(r.converged);
  CHECK_FALSE(r.flagged());
  CHECK(d >= 0.85);
  CHECK(d > d0);
}

TEST_CASE("RVSC p09: RV endocardium propagated from ED (0022) to ES (0023)", "[snake][real]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/rvsc-p09");
  const auto ed = test::read_rvsc_dicom(dir / "P09dicom/P09-0022.dcm");
  const auto es = test::read_rvsc_dicom(dir / "P09dicom/P09-0023.dcm");
  const auto ex_ed =
      test::read_rvsc_contour(dir / "P09contours-manual/P09-0022-icontour-manual.txt");
  const auto ex_es =
      test::read_rvsc_contour(dir / "P09contours-manual/P09-0023-icontour-manual.txt");
  const SnakeResult r_ed = test::rvsc_snake(ed, scale_about_centroid(ex_ed, 0.8));
  const double d_ed = dice_vs(r_ed.samples, ex_ed, ed.image);
  // The propagation's rule: a bright snake starts from the neighbour's result shrunk by
  // init_shrink (default 0.8) about its centroid.
  const double shrink = PropagationParams{}.init_shrink;
  const SnakeResult r_es = test::rvsc_snake(es, scale_about_centroid(r_ed.samples, shrink));
  const double d_es = dice_vs(r_es.samples, ex_es, es.image);
  const double d_static = dice_vs(r_ed.samples, ex_es, es.image);
  INFO("ED Dice " << d_ed << "; ES Dice " << d_es << " (the ED contour itself: " << d_static
                  << "); notes '" << r_ed.note << "' '" << r_es.note << "'");
  CHECK(d_ed >= 0.85);
  CHECK_FALSE(r_es.flagged());
  CHECK(d_es >= 0.80);
  CHECK(d_es > d_static);
}
