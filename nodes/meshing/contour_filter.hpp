// nodes/meshing/contour_filter.hpp — the paper's 1-D Gaussian contour filter across slices
// (section 4, Algorithm 1) with volume preservation, and the in-plane contour geometry that
// meshing.ContourGaussianFilter and meshing.SerialSectionSurface share (slice frames, areas,
// nesting, stack volume). Plain C++, no CGAL.
//
// The filter (one iteration, all nodes updated from the previous iteration's positions):
//   for every point P_c of every contour on slice k, P_u is the nearest point (on the segments,
//   not only the vertices) of the contours of slice k+1 and P_l that of slice k-1 (with
//   match_labels: only contours with the same label); P_c moves to 0.25 P_u + 0.5 P_c + 0.25 P_l,
//   projected back onto slice k's plane, so the node stays on its slice.
//   Where slice k+1 or k-1 is missing (first and last slice, a gap in slice_index, a slice with
//   no contour, or no contour of the same label) the node does not move: as in Algorithm 1, which
//   "returns" when a neighbour slice does not exist. Flagged contours (snakes that failed) are
//   neither moved nor used as neighbours.
//   Neighbours are the slices whose slice_index is k-1 and k+1.
// Volume preservation, after each iteration:
//   Stack:       every contour is scaled in its slice plane about its own area centroid by
//                beta = (V0 / Vn)^(1/2). Scaling in the plane multiplies areas, and so the stack
//                volume, by beta^2: the stack volume is back to V0 (to rounding).
//   PerContour:  each contour scaled by (A0 / An)^(1/2) of its own area: every area is kept.
//   None:        no scaling (the filter shrinks convex shapes).
// What is filtered: a contour's geometry is its `samples` when it has at least 3 of them, else its
// `control_points` (see contour_points). Both point sets are filtered, each against the same kind
// of point set on the neighbour slices, and both are scaled by the same factor about the centroid
// of the geometry polygon; areas and volumes are those of the geometry polygons.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/types/contour.hpp"

namespace cathflow::meshing {

/// An orthonormal in-plane basis (u, v) for a slice of unit normal n, with u x v = n. The same
/// normal always gives the same basis.
struct PlaneFrame {
  Vec3 u, v, n;
  static PlaneFrame from_normal(const Vec3& normal);
  double height(const Vec3& p) const { return dot(p, n); }
  /// In-plane coordinates of p (its components along u and v).
  double x(const Vec3& p) const { return dot(p, u); }
  double y(const Vec3& p) const { return dot(p, v); }
  Vec3 point(double x, double y, double h) const { return u * x + v * y + n * h; }
};

/// The point set that stands for the contour's geometry: samples (>= 3) or else control points.
const std::vector<Vec3>& contour_points(const Contour& c);

/// Signed area (mm^2) of a closed polygon in the frame's plane: positive when counter-clockwise
/// seen from +n.
double polygon_area(const std::vector<Vec3>& pts, const PlaneFrame& f);
/// Area centroid of a closed polygon, projected into the plane of `plane_point` (vertex mean for
/// a polygon of zero area).
Vec3 polygon_centroid(const std::vector<Vec3>& pts, const PlaneFrame& f, const Vec3& plane_point);
/// Even-odd point-in-polygon test in the frame's plane.
bool inside_polygon(const std::vector<Vec3>& pts, const PlaneFrame& f, double x, double y);

/// Nesting depth of each contour of a slice: how many of the slice's other contours contain its
/// first point. Even depth = an outer boundary, odd depth = a hole.
std::vector<int> nesting_depths(const ContourSlice& s, const PlaneFrame& f);

/// Area (mm^2) of the slice's region: outer contours count positive, holes negative.
double slice_area(const ContourSlice& s, const PlaneFrame& f);

/// The common frame of a stack: all slice normals must agree (to 1e-6 after normalising; a
/// reversed normal is accepted and counts as the same plane direction). Throws
/// std::invalid_argument naming the slice otherwise, or when the stack has no slice.
PlaneFrame stack_frame(const ContourStack& s);

/// Stack volume (mm^3) by the method of disks: sum of slice areas times the slab each slice
/// stands for, half the distance to each neighbour (end slices: the whole adjacent spacing; a
/// one-slice stack: thickness 1 mm, i.e. its area).
double stack_volume_mm3(const ContourStack& s);

enum class VolumeMode { None, Stack, PerContour };

struct ContourFilterOptions {
  int iterations = 2;                     // the paper uses 2-4
  VolumeMode volume = VolumeMode::Stack;  // see the header comment
  bool match_labels = true;               // neighbours only among same-label contours
};

struct ContourFilterReport {
  double volume_before_mm3 = 0;
  double volume_after_mm3 = 0;
  std::vector<double> beta;      // per iteration (Stack mode; 1 otherwise)
  std::size_t moved_points = 0;  // point updates over all iterations (both neighbours found)
  std::size_t fixed_points = 0;  // point updates skipped (a neighbour slice missing)
};

/// Runs the filter. Throws std::invalid_argument when the stack's slices are not parallel or a
/// contour has fewer than 3 points or zero area (naming the slice and contour).
ContourStack gaussian_contour_filter(const ContourStack& in, const ContourFilterOptions& opt,
                                     ContourFilterReport* report = nullptr);

}  // namespace cathflow::meshing
