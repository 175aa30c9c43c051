// nodes/segmentation/slice_align.hpp — slice-misalignment correction of a cine short-axis stack.
//
// Each slice of a cine stack is acquired in its own breath-hold, so the heart sits at a slightly
// different in-plane position in each slice. estimate_slice_shifts() finds each slice's shift:
//   - method "centres" (default): the LV blood pool's centre per slice — edge pixels of the first
//     (end-diastolic) phase vote along their gradient for centres 4..40 mm away, weighted by the
//     gradient and by the slice's temporal standard deviation (the beating heart; the static
//     chest wall hardly votes); track "path" (default) picks one of each slice's strongest
//     local vote maxima so that the sum of the strengths minus smoothness x (jump /
//     max_shift_mm)^2 between neighbouring slices is largest (dynamic programming); "greedy"
//     takes the strongest peak near the moving part on the anchor slice, then on each further
//     slice the strongest peak within max_shift_mm of its neighbour's centre. The shift of slice
//     k is its centre minus the anchor's (keep_trend: minus a line fitted through the centres).
//   - "neighbours": normalised cross-correlation of the temporal-std images, each slice against
//     the average of its aligned neighbours, iterated (recovers jitter, not a linear trend);
//   - "pairs": NCC of neighbour pairs (k, k+1), (k, k+2), sub-pixel by a parabolic fit, solved
//     by weighted least squares with the anchor fixed.
// Slices whose motion does not stand out of their noise (beyond the apex) are not registered and
// follow the nearest registered slice. apply_slice_shifts() resamples each slice (bilinear, edge
// values beyond the image) so that every slice lines up with the anchor.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/types/volume.hpp"

namespace cathflow::segmentation {

struct SliceAlignOptions {
  double max_shift_mm = 10;        // search range of a neighbour pair, each axis
  double region_mm = 60;           // half-width of the square region the correlation uses
  int anchor = -1;                 // slice held fixed; -1 = the middle slice
  double smooth_px = 1.0;          // Gaussian sigma applied to the feature images (0 = none)
  std::string feature = "std";     // "std", "deviation" (each phase minus the mean), "mean"
  std::string method = "centres";  // LV centres; "neighbours" (NCC to the neighbours' average),
                                   // "pairs" (chained NCC pairs by least squares)
  double close_mm = 0;             // centres: grey closing radius before the votes (0 = none)
  double min_radius_mm = 4;        // centres: votes start this far from the edge
  double motion_weight = 1;        // centres: votes weighted by |gradient| x (temporal std)^this
  double epicardial_votes = 0.0;   // centres: weight of the outward (epicardial) votes
  std::string track = "path";      // centres: "path" (best path through the stack) or "greedy"
  double smoothness = 3.0;         // centres, path: weight of the (jump / max_shift_mm)^2 penalty
  bool keep_trend = false;   // centres: correct only the jitter about a line through the centres
  int iterations = 30;       // neighbours: at most this many sweeps
  double min_dynamic = 1.6;  // a slice is registered when its motion stands out this much
};

struct SliceShifts {
  int anchor = 0;
  /// Per slice: the estimated displacement of the anatomy in that slice relative to the anchor,
  /// mm [along +i (the image row direction), along +j], the convention of the phantom's truth.
  std::vector<std::array<double, 2>> shift_mm;
  struct Pair {
    int a = 0, b = 0;
    std::array<double, 2> d_mm{0, 0};  // shift(b) - shift(a) measured
    double ncc = 0;                    // peak normalised cross-correlation
  };
  std::vector<Pair> pairs;
  std::vector<double> fit_ncc;   // neighbours: each slice's NCC with its neighbours' average
  std::vector<double> dynamic;   // per slice: motion contrast (95th pct std / median std)
  std::vector<int> informative;  // the slices registered (the others follow the nearest one)
  std::vector<std::array<double, 2>> lv_centre_px;  // centres: the LV centre found per slice
  std::array<double, 2> region_centre_px{0, 0};     // (i, j) of the region's centre
  nlohmann::ordered_json to_json() const;
};

/// Estimates the per-slice in-plane shifts of a cine stack (all phases share one geometry).
/// Throws std::invalid_argument when the phases are empty or their geometries differ.
SliceShifts estimate_slice_shifts(const std::vector<const Volume*>& phases,
                                  const SliceAlignOptions& o = {});

/// The volume with slice k resampled so that its anatomy moves by -shift_mm[k].
Volume apply_slice_shifts(const Volume& v, const SliceShifts& s);

}  // namespace cathflow::segmentation
