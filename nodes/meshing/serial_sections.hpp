// nodes/meshing/serial_sections.hpp — Boissonnat's (1988) surface reconstruction from serial
// sections, as a plain function on core's ContourStack and Mesh (the CGAL code is in
// serial_sections_cgal.cpp; no CGAL header is included here).
//
// Method, for a stack of parallel slices (sorted by height along the common normal; slices with
// no usable contour are dropped):
//   1. per slice, a CGAL constrained Delaunay triangulation (CDT) of its contours, made
//      conforming Gabriel (CGAL make_conforming_Gabriel_2: points are added on contour edges until
//      every contour edge has an empty diametral circle), so every contour edge is an edge of any
//      Delaunay triangulation of the slice's points. Faces are inside when their nesting level
//      (number of contours crossed from infinity) is odd: outer contours, holes, islands;
//   2. per pair of consecutive slices, a CGAL Delaunay_triangulation_3 of both slices' points.
//      Every tetrahedron has a triangle on one slice and its apex on the other (3+1), or an edge
//      on each (2+2). A 3+1 tetrahedron is solid when its triangle is inside on its slice; a 2+2
//      one when neither edge is outside on its slice (inside chord or contour edge): Boissonnat's
//      rule. The solid then meets each slice plane exactly in that slice's region, so the
//      triangles between solid and non-solid tetrahedra, less those lying in the slice planes,
//      join the pairs above and below along the contours;
//   3. non-corresponding contours (Boissonnat & Geiger 1993): a contour of one slice whose region
//      meets nothing of the same kind on the other slice (an outer contour over the other slice's
//      outside, a hole over its inside: a branch or a hole that ends between the slices) gets its
//      medial point (the centre of the largest empty circle of its region, from the CDT's
//      circumcentres) added to the other slice for this pair, so the branch closes as a cone
//      there instead of being bridged to distant contours;
//   4. ends: the first and last slices' contours are extruded outward and capped with their
//      CDT's inside triangles. With end_caps = PartialVolume and contours that carry the snake
//      stage's partial-volume estimates (Contour::fill_fraction, partial_volume_below/above_mm3;
//      segmentation.SnakePropagation), the extrusion at each end is chosen so the volume the end
//      contours stand for is what the image shows there (the method of disks: an end contour of
//      area A stands for A x spacing / 2 inward of its plane, the interpolation to its
//      neighbour, plus A x extrusion outward):
//          extrusion = sum_i A_i ((f_i - 1/2) spacing) + V_i) / sum_i A_i,
//      f_i the fill fraction of the end contour's slab, V_i the structure's volume in the slab
//      beyond (holes count negatively), at least min_end_fraction x spacing. A full end slab with
//      nothing beyond gets half the spacing (the method of disks); a half-filled one a flat cap
//      at its plane; a slab beyond that the structure half fills adds half a spacing. Ends whose
//      contours carry no estimate, and EndCaps::Fixed, use `end_thickness` (default half the
//      slice spacing: the slab each contour stands for).
// The result is a closed, outward-oriented triangle mesh through every contour point (and the
// points added on contour edges), in patient mm. Topology and self-intersection are checked by
// the caller (tests, meshing.MeshMetrics). Around every edge and vertex the choice of the free
// (2+2) tetrahedra is repaired so the surface stays 2-manifold (the fewest flips; degenerate,
// cospherical points otherwise leave alternating fans); a pinch that only forced tetrahedra
// could undo is left (meshing.SerialSectionSurface warns).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "core/types/contour.hpp"
#include "core/types/mesh.hpp"

namespace cathflow::meshing {

enum class EndCaps { PartialVolume, Fixed };

struct SerialSectionOptions {
  /// Outward extrusion of the first and last slices before capping, mm; 0 = half the median
  /// slice spacing (a one-slice stack then needs a value > 0). With EndCaps::PartialVolume it is
  /// used only at an end whose contours carry no fill estimate.
  double end_thickness_mm = 0;
  EndCaps end_caps = EndCaps::PartialVolume;
  /// Least partial-volume extrusion, as a fraction of the slice spacing (a cap needs a height).
  double min_end_fraction = 0.02;
  bool skip_flagged = true;       // ignore contours flagged by the segmentation
  bool add_medial_points = true;  // step 3 above
};

struct SerialSectionReport {
  std::size_t slices = 0;             // slices used
  std::size_t contours = 0;           // contours used
  std::size_t input_points = 0;       // contour points used
  std::size_t conforming_points = 0;  // points added on contour edges (step 1)
  std::size_t medial_points = 0;      // points added for non-corresponding contours (step 3)
  std::size_t tetrahedra = 0;         // finite tetrahedra over all pairs
  std::size_t solid_tetrahedra = 0;
  std::size_t repair_flips = 0;         // free (2+2) tetrahedra flipped to keep edges manifold
  std::size_t skipped_contours = 0;     // flagged or with fewer than 3 points
  std::vector<std::string> notes;       // what was skipped or added, per slice
  double end_thickness_mm[2] = {0, 0};  // extrusion used at the first and last slice
};

/// Builds the surface. Throws std::invalid_argument for a stack it cannot use (no contour,
/// non-parallel slices, two slices in one plane, a one-slice stack without end thickness),
/// naming the slice; std::runtime_error when CGAL fails.
Mesh serial_section_surface(const ContourStack& stack, const SerialSectionOptions& opt,
                            SerialSectionReport* report = nullptr);

}  // namespace cathflow::meshing
