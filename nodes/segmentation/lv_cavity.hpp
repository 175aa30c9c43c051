// nodes/segmentation/lv_cavity.hpp — the LV blood pool of a bright-blood cine short-axis stack,
// found and segmented with no settings: automatic localisation, per-slice ray segmentation that
// keeps the cavity apart from the RV, atria and outflow tracts, and the basal-slice rule.
//
// Localisation (locate_lv). On the middle half of the slices, the temporal mean image of each
// slice is cut at Otsu's level x {0.8, 1, 1.2, 1.4} (and, where the body itself is bright, at
// 0.9 and 1 x a second Otsu level among the brighter pixels), opened with disks of 2, 4 and 6 mm;
// every
// bright component of 3-100 cm² is a candidate, scored by circularity² x (fraction of a band
// 2-8 mm outside it that is dark, i.e. enclosed by myocardium)² x min(1, area / 10 cm²) x how much
// its blood area changes over the cycle (min(1, change / 15 %), at least 0.2: the aorta and other
// round vessels hardly change; used only when there are >= 6 phases to sample the cycle).
// Candidates are then grouped across slices (best candidate per slice within 15 mm in-plane): the
// LV is the group with the highest total, i.e. a bright round region, enclosed by dark muscle, that
// changes with the cycle and runs through several slices. The seed is the group's best candidate
// (its centroid, slice and equivalent radius).
//
// Segmentation (segment_lv), per slice and phase, 64 rays from the cavity centre (in mm, so
// non-square pixels are handled). Blood level b: the median along the rays inside half the
// expected radius. Along each ray the wall is the first run of >= 1 mm below b / 2; the edge is
// where the profile reaches the compact myocardium, m + 0.25 (b - m) with m the darkest value in
// the 8 mm after it (trabeculae and papillary muscles, of intermediate brightness, stay inside
// the cavity as in the expert convention). Leaks are cut three ways: rays far from their
// reference (the previous slice's contour in the same phase, or the seed slice's temporal median
// shape) take the reference's scaled radius; rays beyond 1.15 x a robust ellipse fit take the
// ellipse's; each ray's radius is the median of three neighbouring phases. The cavity is the
// convex hull of the ray contour (holes and wall-side papillary muscles filled). Propagation runs
// from the seed slice outwards in both directions while the cavity is found (at least 0.7 cm²,
// at most half of its rays replaced).
//
// Basal rule: the ventricle contracts in systole, the atria and the outflow tract do not. ED and
// ES phases are the largest and smallest cavity on the seed slice; a slice's contraction is
// 1 - area(ES) / area(ED). Walking from the seed slice towards the base (the end whose outermost
// slices are larger), the LV ends before the first slice whose contraction is below
// max(0.05, 0.35 x the median contraction of all slices found): there the cavity is no longer a
// ventricle enclosed by contracting myocardium (the slice is past the mitral valve plane).
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/types/contour.hpp"
#include "core/types/image.hpp"
#include "core/types/volume.hpp"

namespace cathflow::segmentation {

/// Where the LV blood pool is: a point inside it, with the slice and pixel it lies on.
struct LvSeed {
  Vec3 patient_mm;  // LPS mm
  int slice = -1;   // slice index k
  double col = 0;   // pixel (column i, row j) on that slice
  double row = 0;
  double radius_mm = 0;           // equivalent radius of the region found there (0 = unknown)
  double score = 0;               // localisation score of the chosen group (auto only)
  std::string method;             // "auto" or "user"
  std::vector<int> group_slices;  // slices where the group had a candidate (auto only)
};

/// Finds the LV blood pool in a cine stack (phases of the same geometry). Throws
/// std::runtime_error when the stack holds no round, enclosed, beating bright region.
LvSeed locate_lv(const std::vector<const Volume*>& phases);
/// The best localisations at distinct places (at least 15 mm apart), best first, at most
/// `max_candidates`: segmentation.LvCavity tries the next when a segmentation from the first is
/// implausible. Throws as locate_lv.
std::vector<LvSeed> locate_lv_candidates(const std::vector<const Volume*>& phases,
                                         int max_candidates);
LvSeed locate_lv(const std::vector<Volume>& phases);

/// A seed a user gave in patient mm: the nearest slice and pixel. Throws std::invalid_argument
/// with the volume's patient-space bounds (volume_bounds_text) when the point is outside it.
LvSeed user_seed(const Volume& v, const Vec3& patient_mm);

struct LvSegmentation {
  std::vector<LabelVolume> labels;     // one per phase: 1 = LV cavity (papillary muscles included)
  std::vector<ContourStack> contours;  // one per phase: label "lv_endo" on every LV slice
  std::vector<int> slices;             // the LV slices, ascending
  int seed_slice = -1;
  int ed_phase = -1, es_phase = -1;           // on the seed slice (largest / smallest cavity)
  int base_direction = 0;                     // +1: the base is at higher slice indices, -1: lower
  std::string basal_rule;                     // what ended the LV at the base, in words
  std::string apical_rule;                    // what ended it at the apex
  std::vector<std::vector<double>> area_mm2;  // [phase][slice], 0 off the LV
  std::vector<std::string> warnings;
  nlohmann::ordered_json summary() const;  // slices, areas, rules, warnings (no seed)
};

/// Segments the LV cavity in every phase, from a seed (locate_lv or user_seed).
LvSegmentation segment_lv(const std::vector<const Volume*>& phases, const LvSeed& seed);

/// The mid slice of the seed with the seed and the ED cavity drawn (RGB).
Image2D draw_seed(const Volume& v, const LvSeed& seed, const LvSegmentation* seg = nullptr,
                  int phase = 0);

}  // namespace cathflow::segmentation
