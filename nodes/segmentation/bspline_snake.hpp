// nodes/segmentation/bspline_snake.hpp — closed cubic B-spline snakes on one 2-D slice
// (Jacob, Blu & Unser, "Efficient energies and algorithms for parametric snakes", IEEE TIP 2004).
//
// The reusable algorithm behind segmentation.BSplineSnake and segmentation.SnakePropagation.
// Everything here works in PIXEL coordinates of one slice: x = column, y = row, pixel (i, j) has
// its centre at (i, j). The nodes convert to and from patient millimetres.
//
// Contents
//   ClosedBSpline    the curve r(t) = sum_k c_k beta3(t - k), t in [0, M), M control points
//   SnakeImage       what an energy evaluation reads: per scale level, the normalised smoothed
//                    image, its Laplacian and their cumulative sums along x (Green's theorem)
//   SnakeWeights     energy weights (units documented at each field)
//   SnakeSpec        one snake to evolve: initial control points, polarity, constraints
//   evolve_snakes()  the optimiser: L-BFGS with Armijo backtracking, convergence test, iteration
//                    cap, coarse-to-fine over scale levels, several snakes with containment and
//                    non-overlap constraints (block-coordinate rounds)
//   geometry helpers polygon area, self-intersection test, resampling, fitting control points
//
// Energy of one snake (all region integrals are line integrals along the curve, so one energy
// evaluation costs O(curve samples), never O(area)):
//   E = w_region * E_region + w_flux * E_flux + w_regularity * E_reg + w_constraint * E_constr
//   E_region = -s (mu_in - mu_band): mean normalised intensity inside the curve minus the mean in a
//              band of width `band_width_px` just outside it (between r(t) and the offset curve
//              r(t) + d n(t)); s = +1 for a bright object, -1 for a dark one.
//   E_flux   = s (1/L) * flux of grad I out through the curve = s (1/L) * integral of
//              Laplacian(I) inside (divergence theorem): the mean outward normal derivative,
//              intensity / pixel (most negative on the edge of a bright object).
//   E_reg    = var(|r'(t)|^2) / mean(|r'(t)|^2)^2: zero for an even (constant-speed)
//              parametrisation; keeps control points evenly spread, which prevents loops.
//   E_constr = mean over samples of max(0, violation_px)^2, violation measured on the signed
//              distance map of the other snake (inside-of and outside-of constraints).
// The gradient of the discretised energy is exact (tested against finite differences).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cathflow::snake {

struct Point2 {
  double x = 0, y = 0;
  Point2 operator+(const Point2& o) const { return {x + o.x, y + o.y}; }
  Point2 operator-(const Point2& o) const { return {x - o.x, y - o.y}; }
  Point2 operator*(double s) const { return {x * s, y * s}; }
};

// ---------------------------------------------------------------------------------------------
// Curve

/// Uniform closed cubic B-spline with M >= 3 control points (first not repeated).
class ClosedBSpline {
 public:
  ClosedBSpline() = default;
  explicit ClosedBSpline(std::vector<Point2> control_points);

  int size() const { return static_cast<int>(c_.size()); }
  const std::vector<Point2>& control_points() const { return c_; }
  Point2 eval(double t) const;
  Point2 derivative(double t) const;
  Point2 second_derivative(double t) const;
  /// `per_span` samples per knot interval, at t = i / per_span.
  std::vector<Point2> sample(int per_span) const;

  /// Least-squares control points of an M-point spline through a closed polygon (resampled by
  /// arc length); the result is oriented counter-clockwise in (x, y) (positive signed area).
  static ClosedBSpline fit(const std::vector<Point2>& polygon, int m);

 private:
  std::vector<Point2> c_;
};

// ---------------------------------------------------------------------------------------------
// Geometry helpers (polygons are closed, first point not repeated)

/// Signed area (shoelace); positive when counter-clockwise in (x, y).
double signed_area(const std::vector<Point2>& polygon);
double perimeter(const std::vector<Point2>& polygon);
Point2 centroid(const std::vector<Point2>& polygon);
/// True when two non-adjacent edges cross (or touch).
bool self_intersects(const std::vector<Point2>& polygon);
/// Even-odd point in polygon.
bool inside_polygon(const std::vector<Point2>& polygon, Point2 p);
/// n points evenly spaced by arc length along the closed polygon.
std::vector<Point2> resample_closed(const std::vector<Point2>& polygon, int n);
/// Scales about the centroid (factor < 1 shrinks).
std::vector<Point2> scale_about_centroid(const std::vector<Point2>& polygon, double factor);

// ---------------------------------------------------------------------------------------------
// Precomputed image

struct SnakeImageOptions {
  double sigma_px = 1.0;  // smoothing of the finest level (pixels)
  int levels = 3;         // coarse-to-fine levels; level l is smoothed with sigma_px * 2^l
  double low_percentile = 1, high_percentile = 99;  // intensity normalisation to [0, 1]
};

/// A float image, row-major, width*height values.
struct ImageF {
  int width = 0, height = 0;
  std::vector<float> pixels;
  float at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
};

class SnakeImage {
 public:
  struct Level {
    double sigma_px = 1;
    ImageF image;      // normalised, smoothed
    ImageF laplacian;  // of `image`
    // Cumulative sums along x: cum[j * (w + 1) + k] = sum of the first k pixels of row j, so the
    // integral from x = -0.5 to x is the linear interpolation of the table at k = x + 0.5.
    std::vector<double> cum_image, cum_laplacian;
  };

  SnakeImage() = default;
  /// Builds all levels from raw pixels (any scale; normalised by percentiles).
  static SnakeImage build(const ImageF& raw, const SnakeImageOptions& options = {});

  int width() const { return width_; }
  int height() const { return height_; }
  int levels() const { return static_cast<int>(levels_.size()); }
  const Level& level(int l) const { return levels_[l]; }
  /// Normalisation used: normalised = (raw - offset) * gain.
  double offset() const { return offset_; }
  double gain() const { return gain_; }

 private:
  int width_ = 0, height_ = 0;
  double offset_ = 0, gain_ = 1;
  std::vector<Level> levels_;
};

// ---------------------------------------------------------------------------------------------
// Snakes

struct SnakeWeights {
  double region = 1.0;       // weight of E_region (E_region is in normalised intensity, 0..1)
  double flux = 6.0;         // pixels: multiplies E_flux (normalised intensity / pixel)
  double regularity = 0.2;   // weight of E_reg (dimensionless)
  double constraint = 1.0;   // per pixel^2 of mean squared constraint violation
  double band_width_px = 4;  // width of the outside band of the region term (pixels)
  double constraint_margin_px = 0.5;  // gap kept between constrained curves (pixels)
};

enum class Polarity { Auto, Bright, Dark };

struct SnakeSpec {
  std::string label;
  std::vector<Point2> control_points;  // initial, M >= 3
  Polarity polarity = Polarity::Auto;  // Auto: the sign of the contrast of the initial curve
  int inside_of = -1;                  // index of the snake this one must stay inside, -1 none
  std::vector<int> outside_of;         // snakes this one must not overlap
};

struct SnakeOptions {
  SnakeWeights weights;
  int samples_per_span = 10;
  int max_iterations = 200;        // per level
  double tolerance_px = 0.01;      // converged when no control point moved more than this ...
  double energy_tolerance = 1e-7;  // ... or the relative energy decrease is below this
  double max_step_px = 2.0;        // largest control point move in one iteration
  int lbfgs_memory = 6;
  int max_rounds = 4;      // block-coordinate rounds when snakes are coupled
  double min_area_px = 4;  // smaller (or inverted) curves are flagged as collapsed
};

struct SnakeResult {
  std::string label;
  std::vector<Point2> control_points;
  std::vector<Point2> samples;  // samples_per_span per knot interval
  bool converged = false;
  int iterations = 0;   // summed over levels and rounds
  double energy = 0;    // final total energy at the finest level
  double contrast = 0;  // s * (mu_in - mu_band) at the finest level (normalised intensity)
  double area_px = 0;
  // Mean RAW intensity (the units of the image given to SnakeImage::build, at the finest level's
  // smoothing) inside the curve and in the band outside it.
  double mean_inside = 0, mean_band = 0;
  double sign = 1;  // the polarity used, +1 bright, -1 dark
  bool left_image = false, collapsed = false, self_intersecting = false;
  bool flagged() const { return left_image || collapsed || self_intersecting; }
  std::string note;  // why flagged / not converged, empty when fine
};

/// Evolves the snakes together on one slice. Throws std::invalid_argument for bad specs (fewer
/// than 3 control points, constraint indices out of range, a snake constrained by itself).
std::vector<SnakeResult> evolve_snakes(const SnakeImage& image, const std::vector<SnakeSpec>& specs,
                                       const SnakeOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Energy evaluation (exposed for tests and the bench)

struct EnergyTerms {
  double total = 0, region = 0, flux = 0, regularity = 0, constraint = 0;
  double mu_in = 0, mu_band = 0, area = 0, length = 0;
};

/// Energy of one curve at one level, and optionally its gradient with respect to the control
/// points (`grad` resized to M). `sign` +1 bright object / -1 dark. `inner_*`: region integrals
/// of a snake held inside this one (its interior is excluded from "inside"), zero if none.
/// `constraint_maps` signed-distance maps (positive outside) with +1 = must be inside, -1 =
/// must be outside.
struct ConstraintMap {
  const ImageF* signed_distance = nullptr;
  double direction = 1;  // +1: stay inside (distance <= -margin), -1: stay outside
};
EnergyTerms snake_energy(const SnakeImage::Level& level, int width, int height,
                         const std::vector<Point2>& control_points, double sign,
                         const SnakeWeights& weights, int samples_per_span,
                         const std::vector<ConstraintMap>& constraint_maps, double inner_intensity,
                         double inner_area, std::vector<Point2>* grad);

/// Signed distance map of a closed polygon on a width x height grid (pixels, negative inside).
ImageF signed_distance_map(const std::vector<Point2>& polygon, int width, int height);

}  // namespace cathflow::snake
