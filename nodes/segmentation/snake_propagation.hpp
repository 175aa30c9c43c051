// nodes/segmentation/snake_propagation.hpp — B-spline snakes on volumes: the params the snake
// nodes share, one slice of contours evolved together (labels -> polarity and constraints), and
// the propagation over slices and phases behind segmentation.SnakePropagation.
//
// Labels decide the coupling of the snakes of one slice: "<chamber>_<kind>" (lv_endo, lv_epi,
// rv_endo, ...). X_endo is kept inside X_epi (and X_epi's region term then uses the myocardial
// ring between them); contours of different chambers may not overlap, except two epicardia
// (which share the septum). With polarity "by_label", *_endo snakes look for a bright blood pool,
// *_epi snakes for dark myocardium, other labels decide from their initial contour.
//
// Propagation (see PropagationParams for the numbers):
//   1. converge on the start slice and phase (the only slice/phase of the initial contours);
//   2. slices: walk up and down from the start slice, each slice initialised from the converged
//      neighbour of the same phase (bright snakes shrunk by init_shrink about their centroid); a
//      label stops (its structure has ended) at the first slice where its converged snake is
//      flagged, or its contrast drops below end_contrast_fraction of the start slice's, or its area
//      drops below end_area_fraction of the start slice's (or min_area_mm2), or its area grows by
//      more than max_area_growth over the neighbour's (a leak into another structure). A flagged
//      snake is kept there (flagged); an ended one is not;
//   3. phases: on every slice reached, phase p0 -> p0+1 -> ... -> N-1 (then 0 .. p0-1 when the
//      start phase is not 0), each phase initialised from the last accepted phase of that slice;
//      the structure is absent from that slice at that phase (ended, not stored; the next phase
//      starts again from the last accepted contour) when its contrast drops below
//      end_phase_contrast_fraction of that slice's start-phase contrast (a structure that moves
//      out of the slab — the base in systole — loses contrast with its blood fraction), or its
//      area below end_area_fraction of that slice's start-phase area. Slices are independent
//      here and run in parallel.
//   4. partial volume (the ends of the stack): the image of a slab averages its depth, so a slab
//      the structure fills over a fraction f of its depth shows f times the full contrast
//      between inside and the band outside, whatever lies beyond the end (linear mixing). Per
//      phase and label, each accepted contour's fill_fraction = its raw contrast / the highest
//      among the accepted contours of that label within two slices (at most 1); past each end
//      (the first slab beyond the outermost accepted slice) the snake converged there (the
//      ended cell, or a probe started like a neighbour) gives that slab's fill against the same
//      reference (at most the end slab's fill: a structure tapers towards its end, and a bright
//      neighbour structure beyond must not count), and fill x min(its area, the end contour's
//      area) x slice spacing is the
//      structure's volume there that the stack holds no contour for
//      (Contour::partial_volume_below/above_mm3). meshing.SerialSectionSurface places its end
//      caps from these (param end_caps).
// Every slice/phase/label gets a diagnostics entry: status ok | flagged | ended, converged,
// iterations, energy, contrast, area, mean raw intensities inside and in the band, and for
// accepted contours the fill fraction and the partial volumes beyond the ends.
#pragma once

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/graph/node.hpp"
#include "core/types/contour.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/bspline_snake.hpp"

namespace cathflow::snake {

/// The params of segmentation.BSplineSnake (and of SnakePropagation's snakes), in node units.
struct SnakeParams {
  int control_points = 16;
  double region_weight = 1.0;
  // px. 6 rather than 2: on partial-volume slabs (apex, base) the intensity ramp is wide and
  // the region term alone settles outside its middle; a stronger edge term holds the contour
  // where the blood fills half the slab (phantom: worst Dice 0.945 -> 0.959; RVSC p09 0020
  // 0.950 -> 0.953, 0022 -> 0023 0.930 -> 0.945; bench/snakes --set=flux_weight=...).
  double flux_weight = 6.0;
  double regularity_weight = 0.2;
  double constraint_weight = 1.0;  // 1/px^2
  double band_width_mm = 4.0;
  double smoothing_mm = 1.0;  // Gaussian sigma of the finest level
  int levels = 3;
  int max_iterations = 200;  // per level
  double tolerance_px = 0.01;
  std::string polarity = "by_label";  // by_label | auto | bright | dark
  double min_area_mm2 = 10;           // smaller snakes are flagged as collapsed
};

/// Adds the snake params to a declaration, documented with units and ranges.
NodeDecl declare_snake_params(NodeDecl&& d);
SnakeParams read_snake_params(const Params& p);

/// One slice of a volume as a float image.
ImageF slice_image(const Volume& v, int slice);
/// Patient mm -> pixel (x, y) of slice `slice`; throws std::invalid_argument when the point lies
/// more than half a slice step off that slice's plane.
Point2 patient_to_pixel(const VolumeGeometry& g, int slice, const Vec3& p, const std::string& what);
Vec3 pixel_to_patient(const VolumeGeometry& g, int slice, Point2 q);
/// Mean in-plane pixel spacing (mm).
double pixel_mm(const VolumeGeometry& g);
/// The ContourSlice frame (origin on the plane, unit normal) of slice `slice`.
ContourSlice empty_contour_slice(const VolumeGeometry& g, int slice);

/// Control points (pixels) and label of one snake on a slice.
struct SliceSnake {
  std::string label;
  std::vector<Point2> control_points;
  Polarity polarity = Polarity::Auto;  // resolved (not by_label)
};

/// Constraints and polarities from the labels (see the header comment).
std::vector<SnakeSpec> specs_from_labels(const std::vector<SliceSnake>& snakes);
Polarity polarity_for(const std::string& label, const std::string& mode);

/// Evolves the snakes of one slice together.
std::vector<SnakeResult> run_slice(const Volume& v, int slice,
                                   const std::vector<SliceSnake>& snakes, const SnakeParams& p);

/// Converts a result to a patient-space contour of slice `slice`.
Contour to_contour(const VolumeGeometry& g, int slice, const SnakeResult& r, double pixel_area_mm2);

/// Fits M control points (pixels) to a contour's samples (or its control points when it has no
/// samples) on slice `slice`.
std::vector<Point2> control_points_from_contour(const VolumeGeometry& g, int slice,
                                                const Contour& c, int m);

struct PropagationParams {
  bool propagate_slices = true;
  bool propagate_phases = true;
  double end_area_fraction = 0.15;
  double end_contrast_fraction = 0.5;        // slices: of the start slice's contrast
  double end_phase_contrast_fraction = 0.7;  // phases: of this slice's start-phase contrast
  double max_area_growth = 1.6;
  // A bright (blood-pool) snake starts on the next slice/phase from its neighbour's converged
  // contour scaled by this factor about its centroid: region snakes expand into a bright pool
  // reliably but may stay stuck outside one that shrank (systole). Dark snakes start unscaled.
  double init_shrink = 0.8;
  // Estimate each accepted contour's slab fill and the partial volume beyond each end of each
  // structure (step 4 of the header comment), carried in the contours for the surface's caps.
  bool partial_volume = true;
};

struct PropagationResult {
  std::vector<ContourStack> stacks;  // one per phase, in phase order
  nlohmann::ordered_json diagnostics;
  int flagged = 0, not_converged = 0, ended = 0;
};

/// Runs the whole propagation. `phases` ordered by phase index (same geometry); `initial`: the
/// stacks from the initial contours (all phases; exactly one slice of one phase may hold
/// contours). `progress` (may be empty) gets 0..1; `stop` (may be empty) aborts when true.
PropagationResult propagate_snakes(const std::vector<std::shared_ptr<const Volume>>& phases,
                                   const std::vector<std::shared_ptr<const ContourStack>>& initial,
                                   const SnakeParams& sp, const PropagationParams& pp,
                                   const std::function<void(double)>& progress = {},
                                   const std::function<bool()>& stop = {});

}  // namespace cathflow::snake
