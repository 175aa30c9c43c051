// cathflow/core/types/contour.hpp — contours on image slices (port type `ContourStack`).
//
// One ContourStack per cardiac phase: per slice, the closed contours found there (LV
// endocardium, epicardium, RV ...), each with its B-spline control points and dense samples,
// in patient coordinates (mm).
#pragma once

#include <string>
#include <vector>

#include "core/math/linalg.hpp"

namespace cathflow {

struct Contour {
  std::string label;                 // "lv_endo", "lv_epi", "rv_endo", ...
  std::vector<Vec3> control_points;  // patient mm (closed curve, first point not repeated)
  std::vector<Vec3> samples;         // dense samples along the curve, patient mm
  bool converged = true;
  bool flagged = false;  // left the image, collapsed or self-intersected
  std::string note;
  // Snake diagnostics (0 for contours that were not evolved, e.g. manual ones).
  int iterations = 0;  // optimiser iterations, summed over scale levels
  double energy =
      0;  // final snake energy (dimensionless, see nodes/segmentation/bspline_snake.hpp)
  // Partial-volume diagnostics of the snake stage (segmentation.SnakePropagation), in raw image
  // units; NaN / -1 / 0 where not measured (manual contours, other sources).
  double mean_inside = 0;     // mean raw intensity inside the contour
  double mean_band = 0;       // mean raw intensity in the band just outside it
  double fill_fraction = -1;  // estimated fraction of its slab's depth the structure fills
                              // (0..1; -1 = unknown)
  // Estimated volume (mm^3) of this contour's structure in the neighbouring slab along -normal
  // (below) / +normal (above) for which the stack holds no contour of this label: the
  // partial-volume remainder beyond an end of the structure; 0 = none or not measured.
  double partial_volume_below_mm3 = 0;
  double partial_volume_above_mm3 = 0;
};

struct ContourSlice {
  int slice_index = 0;
  Vec3 origin;           // a point of the slice plane (patient mm)
  Vec3 normal{0, 0, 1};  // unit slice normal
  std::vector<Contour> contours;
};

struct ContourStack {
  std::vector<ContourSlice> slices;  // ordered by position along the normal
  int phase_index = 0;
  int phase_count = 1;
  double trigger_time_ms = 0;
  double nominal_interval_ms = 0;  // RR interval of the acquisition (from the volume), 0 = unknown
};

}  // namespace cathflow
