// nodes/segmentation/snake_propagation.cpp — snakes on volume slices and their propagation over
// slices and phases (see snake_propagation.hpp for the rules).
#include "nodes/segmentation/snake_propagation.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/sys/parallel.hpp"
#include "nodes/segmentation/binary_ops.hpp"

namespace cathflow::snake {

// ---------------------------------------------------------------------------------------------
// Params

NodeDecl declare_snake_params(NodeDecl&& d) {
  return std::move(d)
      .param(ParamDecl::integer("control_points", 16,
                                "number M of control points of each closed cubic B-spline snake")
                 .range(4, 100))
      .param(ParamDecl::real("region_weight", 1.0,
                             "weight of the region term: minus the contrast between the mean "
                             "intensity inside the curve and in a band outside it (intensities "
                             "normalised to 0..1 by the 1st and 99th percentiles of the slice)")
                 .range(0, 100))
      .param(ParamDecl::real("flux_weight", 6.0,
                             "weight of the gradient-flux term (the mean normal derivative of the "
                             "smoothed normalised image along the curve, per pixel); unit: pixels")
                 .range(0, 100)
                 .with_unit("px"))
      .param(ParamDecl::real("regularity_weight", 0.2,
                             "weight of the regularity term var(|r'|^2)/mean(|r'|^2)^2, which "
                             "keeps the parametrisation even and prevents loops (dimensionless)")
                 .range(0, 100))
      .param(ParamDecl::real("constraint_weight", 1.0,
                             "weight of the mean squared violation (pixels^2) of the constraints "
                             "between snakes of one slice (endo inside epi, chambers apart)")
                 .range(0, 1000)
                 .with_unit("1/px^2"))
      .param(ParamDecl::real("band_width_mm", 4.0,
                             "width of the band outside the curve that the region term compares "
                             "the inside with; keep it below the wall thickness")
                 .range(0.5, 50)
                 .with_unit("mm"))
      .param(ParamDecl::real("smoothing_mm", 1.0,
                             "Gaussian smoothing (sigma) of the finest scale level; level l uses "
                             "sigma * 2^l")
                 .range(0, 20)
                 .with_unit("mm"))
      .param(ParamDecl::integer("levels", 3, "coarse-to-fine scale levels").range(1, 6))
      .param(ParamDecl::integer("max_iterations", 200,
                                "iteration cap of the optimiser (L-BFGS with Armijo line search) "
                                "per scale level")
                 .range(0, 10000))
      .param(ParamDecl::real("tolerance_px", 0.01,
                             "convergence: stop when no control point moved more than this in an "
                             "iteration (or the energy stopped decreasing)")
                 .range(1e-6, 10)
                 .with_unit("px"))
      .param(ParamDecl::choice("polarity", "by_label", {"by_label", "auto", "bright", "dark"},
                               "what the snake encloses: by_label (*_endo bright blood, *_epi dark "
                               "myocardium, others auto), auto (from the initial contour's "
                               "contrast), bright or dark"))
      .param(ParamDecl::real("min_area_mm2", 10.0,
                             "a converged snake smaller than this is flagged as collapsed")
                 .range(0, 1e6)
                 .with_unit("mm^2"));
}

SnakeParams read_snake_params(const Params& p) {
  SnakeParams s;
  s.control_points = static_cast<int>(p.get_int("control_points"));
  s.region_weight = p.get_float("region_weight");
  s.flux_weight = p.get_float("flux_weight");
  s.regularity_weight = p.get_float("regularity_weight");
  s.constraint_weight = p.get_float("constraint_weight");
  s.band_width_mm = p.get_float("band_width_mm");
  s.smoothing_mm = p.get_float("smoothing_mm");
  s.levels = static_cast<int>(p.get_int("levels"));
  s.max_iterations = static_cast<int>(p.get_int("max_iterations"));
  s.tolerance_px = p.get_float("tolerance_px");
  s.polarity = p.get_enum("polarity");
  s.min_area_mm2 = p.get_float("min_area_mm2");
  return s;
}

// ---------------------------------------------------------------------------------------------
// Geometry

ImageF slice_image(const Volume& v, int slice) {
  const auto& g = v.geom;
  if (slice < 0 || slice >= g.size[2])
    throw std::invalid_argument("slice " + std::to_string(slice) +
                                " is out of range: the volume has slices 0.." +
                                std::to_string(g.size[2] - 1));
  if (v.voxels.size() != g.voxel_count())
    throw std::invalid_argument("volume has " + std::to_string(v.voxels.size()) +
                                " voxels, expected " + std::to_string(g.voxel_count()) +
                                " for its geometry");
  ImageF im;
  im.width = g.size[0];
  im.height = g.size[1];
  const std::size_t n = static_cast<std::size_t>(im.width) * im.height;
  im.pixels.assign(v.voxels.begin() + static_cast<std::ptrdiff_t>(n * slice),
                   v.voxels.begin() + static_cast<std::ptrdiff_t>(n * (slice + 1)));
  return im;
}

Point2 patient_to_pixel(const VolumeGeometry& g, int slice, const Vec3& p,
                        const std::string& what) {
  const Vec3 ijk = inverse(g.index_to_patient).transform_point(p);
  if (std::abs(ijk.z - slice) > 0.5 + 1e-6) {
    std::ostringstream os;
    os << what << ": the point (" << p.x << ", " << p.y << ", " << p.z << ") mm lies "
       << (ijk.z - slice) << " slice steps off the plane of slice " << slice
       << " (expected within 0.5); " << segmentation::volume_bounds_text(g);
    throw std::invalid_argument(os.str());
  }
  return {ijk.x, ijk.y};
}

Vec3 pixel_to_patient(const VolumeGeometry& g, int slice, Point2 q) {
  return g.to_patient({q.x, q.y, static_cast<double>(slice)});
}

double pixel_mm(const VolumeGeometry& g) {
  return 0.5 * (g.spacing[0] + g.spacing[1]);
}

ContourSlice empty_contour_slice(const VolumeGeometry& g, int slice) {
  ContourSlice s;
  s.slice_index = slice;
  s.origin = g.to_patient({0, 0, static_cast<double>(slice)});
  const Vec3 step = g.index_to_patient.transform_vector({0, 0, 1});
  const Vec3 n = cross(g.index_to_patient.transform_vector({1, 0, 0}),
                       g.index_to_patient.transform_vector({0, 1, 0}));
  Vec3 nn = normalized(n);
  if (dot(nn, step) < 0) nn = -nn;  // along increasing slice index
  s.normal = nn;
  return s;
}

// ---------------------------------------------------------------------------------------------
// One slice

namespace {
std::string chamber_of(const std::string& label) {
  const auto u = label.find('_');
  return u == std::string::npos ? label : label.substr(0, u);
}
std::string kind_of(const std::string& label) {
  const auto u = label.rfind('_');
  return u == std::string::npos ? std::string() : label.substr(u + 1);
}
}  // namespace

Polarity polarity_for(const std::string& label, const std::string& mode) {
  if (mode == "bright") return Polarity::Bright;
  if (mode == "dark") return Polarity::Dark;
  if (mode == "auto") return Polarity::Auto;
  const std::string k = kind_of(label);
  if (k == "endo") return Polarity::Bright;
  if (k == "epi") return Polarity::Dark;
  return Polarity::Auto;
}

std::vector<SnakeSpec> specs_from_labels(const std::vector<SliceSnake>& snakes) {
  const int n = static_cast<int>(snakes.size());
  std::vector<SnakeSpec> specs(n);
  for (int i = 0; i < n; ++i) {
    specs[i].label = snakes[i].label;
    specs[i].control_points = snakes[i].control_points;
    specs[i].polarity = snakes[i].polarity;
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      const std::string ci = chamber_of(snakes[i].label), cj = chamber_of(snakes[j].label);
      const std::string ki = kind_of(snakes[i].label), kj = kind_of(snakes[j].label);
      if (ci == cj) {
        if (ki == "endo" && kj == "epi") specs[i].inside_of = j;
      } else if (!(ki == "epi" && kj == "epi")) {
        specs[i].outside_of.push_back(j);
      }
    }
  return specs;
}

std::vector<SnakeResult> run_slice(const Volume& v, int slice,
                                   const std::vector<SliceSnake>& snakes, const SnakeParams& p) {
  const double mm = pixel_mm(v.geom);
  SnakeImageOptions io;
  io.sigma_px = p.smoothing_mm / mm;
  io.levels = p.levels;
  const SnakeImage im = SnakeImage::build(slice_image(v, slice), io);
  SnakeOptions o;
  o.weights.region = p.region_weight;
  o.weights.flux = p.flux_weight;
  o.weights.regularity = p.regularity_weight;
  o.weights.constraint = p.constraint_weight;
  o.weights.band_width_px = p.band_width_mm / mm;
  o.max_iterations = p.max_iterations;
  o.tolerance_px = p.tolerance_px;
  o.min_area_px = p.min_area_mm2 / (v.geom.spacing[0] * v.geom.spacing[1]);
  return evolve_snakes(im, specs_from_labels(snakes), o);
}

Contour to_contour(const VolumeGeometry& g, int slice, const SnakeResult& r,
                   double pixel_area_mm2) {
  Contour c;
  c.label = r.label;
  for (const auto& q : r.control_points) c.control_points.push_back(pixel_to_patient(g, slice, q));
  for (const auto& q : r.samples) c.samples.push_back(pixel_to_patient(g, slice, q));
  c.converged = r.converged;
  c.flagged = r.flagged();
  c.note = r.note;
  c.iterations = r.iterations;
  c.energy = r.energy;
  c.mean_inside = r.mean_inside;
  c.mean_band = r.mean_band;
  return c;
}

std::vector<Point2> control_points_from_contour(const VolumeGeometry& g, int slice,
                                                const Contour& c, int m) {
  const auto& src = c.samples.size() >= 3 ? c.samples : c.control_points;
  std::vector<Point2> poly;
  poly.reserve(src.size());
  for (std::size_t i = 0; i < src.size(); ++i)
    poly.push_back(
        patient_to_pixel(g, slice, src[i], "contour '" + c.label + "' point " + std::to_string(i)));
  return ClosedBSpline::fit(poly, m).control_points();
}

// ---------------------------------------------------------------------------------------------
// Propagation

namespace {

struct Cell {  // one label on one slice and phase
  bool present = false;
  SnakeResult result;
  std::string status;  // ok | flagged | ended
  std::string reason;
  // Partial-volume estimates (see PropagationParams::partial_volume).
  double fill = -1;
  double pv_below = 0, pv_above = 0;  // mm^3 beyond the structure's ends (slice -1 / +1)
  std::string pv_note;
};

/// Raw contrast (s * (mean inside - mean band)) of a result, in image units.
double raw_contrast(const SnakeResult& r) {
  return r.sign * (r.mean_inside - r.mean_band);
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}

}  // namespace

PropagationResult propagate_snakes(const std::vector<std::shared_ptr<const Volume>>& phases,
                                   const std::vector<std::shared_ptr<const ContourStack>>& initial,
                                   const SnakeParams& sp, const PropagationParams& pp,
                                   const std::function<void(double)>& progress,
                                   const std::function<bool()>& stop) {
  const int np = static_cast<int>(phases.size());
  if (np == 0) throw std::invalid_argument("no phase volumes");
  const VolumeGeometry& g = phases[0]->geom;
  for (int p = 0; p < np; ++p) {
    const auto& gp = phases[p]->geom;
    if (gp.size != g.size || max_abs_diff(gp.index_to_patient, g.index_to_patient) > 1e-6)
      throw std::invalid_argument("phase " + std::to_string(p) +
                                  " has another geometry than phase 0 (size or "
                                  "orientation differ): all phases must share one geometry");
  }
  const int nz = g.size[2];
  const double px_area = g.spacing[0] * g.spacing[1];
  // The start: exactly one slice of one phase holds contours.
  int p0 = -1, s0 = -1;
  std::vector<Contour> start;
  for (const auto& st : initial) {
    if (!st) continue;
    for (const auto& sl : st->slices) {
      if (sl.contours.empty()) continue;
      if (p0 >= 0 && (p0 != st->phase_index || s0 != sl.slice_index))
        throw std::invalid_argument(
            "the initial contours lie on more than one slice/phase (slice " + std::to_string(s0) +
            " phase " + std::to_string(p0) + " and slice " + std::to_string(sl.slice_index) +
            " phase " + std::to_string(st->phase_index) +
            "): expected one start slice of one phase");
      p0 = st->phase_index;
      s0 = sl.slice_index;
      start.insert(start.end(), sl.contours.begin(), sl.contours.end());
    }
  }
  if (p0 < 0)
    throw std::invalid_argument(
        "the initial contours are empty: expected contours on one slice of one phase");
  if (p0 >= np)
    throw std::invalid_argument("the initial contours are on phase " + std::to_string(p0) +
                                " but there are only " + std::to_string(np) + " phase volumes");
  if (s0 < 0 || s0 >= nz)
    throw std::invalid_argument("the initial contours are on slice " + std::to_string(s0) +
                                ", expected 0.." + std::to_string(nz - 1));
  std::vector<std::string> labels;
  std::vector<SliceSnake> init;
  for (const auto& c : start) {
    if (std::find(labels.begin(), labels.end(), c.label) != labels.end())
      throw std::invalid_argument("two initial contours are labelled '" + c.label + "' on slice " +
                                  std::to_string(s0) + ": labels must be unique on a slice");
    labels.push_back(c.label);
    SliceSnake s;
    s.label = c.label;
    s.polarity = polarity_for(c.label, sp.polarity);
    s.control_points = control_points_from_contour(g, s0, c, sp.control_points);
    init.push_back(std::move(s));
  }
  const int nl = static_cast<int>(labels.size());
  // cells[phase][slice][label]
  std::vector<std::vector<std::vector<Cell>>> cells(
      np, std::vector<std::vector<Cell>>(nz, std::vector<Cell>(nl)));
  std::atomic<int> done{0};
  const int total_work = np * nz;
  auto tick = [&] {
    const int d = ++done;
    if (progress) progress(std::min(1.0, double(d) / total_work));
  };
  auto stopped = [&] { return stop && stop(); };

  // Polarity resolved on the start slice, then kept.
  std::vector<Polarity> pol(nl);
  // 1. start slice
  {
    const auto res = run_slice(*phases[p0], s0, init, sp);
    for (int l = 0; l < nl; ++l) {
      if (res[l].flagged())
        throw std::runtime_error("the snake '" + labels[l] + "' on the start slice " +
                                 std::to_string(s0) + ", phase " + std::to_string(p0) +
                                 " failed: " + res[l].note +
                                 "; check the initial contour and the weights");
      if (res[l].contrast <= 0)
        throw std::runtime_error("the snake '" + labels[l] + "' on the start slice " +
                                 std::to_string(s0) + ", phase " + std::to_string(p0) +
                                 " found no contrast (" + fmt(res[l].contrast) +
                                 "): the polarity does not match the image");
      pol[l] = res[l].sign > 0 ? Polarity::Bright : Polarity::Dark;
      {
        Cell c0;
        c0.present = true, c0.result = res[l], c0.status = "ok";
        cells[p0][s0][l] = std::move(c0);
      }
    }
    tick();
  }
  const double min_area_px = sp.min_area_mm2 / px_area;
  // Acceptance against a reference (contrast, area) and the previous area.
  auto judge = [&](Cell& c, double ref_contrast, double ref_area, double prev_area,
                   double fraction) {
    const SnakeResult& r = c.result;
    if (r.flagged()) {
      c.present = true;
      c.status = "flagged";
      c.reason = r.note;
      return false;
    }
    std::string why;
    if (r.contrast < fraction * ref_contrast)
      why = "contrast " + fmt(r.contrast) + " < " + fmt(fraction) + " x " + fmt(ref_contrast);
    else if (r.area_px < pp.end_area_fraction * ref_area || r.area_px < min_area_px)
      why = "area " + fmt(r.area_px * px_area) + " mm^2 < " + fmt(pp.end_area_fraction) + " x " +
            fmt(ref_area * px_area);
    else if (prev_area > 0 && r.area_px > pp.max_area_growth * prev_area)
      why = "area grew " + fmt(r.area_px / prev_area) + "x over the neighbour (> " +
            fmt(pp.max_area_growth) + "): a leak";
    if (!why.empty()) {
      c.present = false;
      c.status = "ended";
      c.reason = "structure ended: " + why;
      return false;
    }
    c.present = true;
    c.status = "ok";
    return true;
  };
  auto snakes_from = [&](const std::vector<int>& active,
                         const std::vector<std::vector<Point2>>& cps) {
    std::vector<SliceSnake> v;
    for (int l : active) {
      std::vector<Point2> c = cps[l];
      if (pol[l] == Polarity::Bright && pp.init_shrink != 1.0) {
        // Scaling the control points scales the curve (affine invariance of B-splines).
        const Point2 m = centroid(ClosedBSpline(c).sample(8));
        for (auto& q : c) q = m + (q - m) * pp.init_shrink;
      }
      v.push_back(SliceSnake{labels[l], std::move(c), pol[l]});
    }
    return v;
  };
  // 2. slices at the start phase
  if (pp.propagate_slices) {
    for (int dir : {+1, -1}) {
      std::vector<int> active(nl);
      for (int l = 0; l < nl; ++l) active[l] = l;
      std::vector<std::vector<Point2>> cps(nl);
      std::vector<double> prev_area(nl);
      for (int l = 0; l < nl; ++l)
        cps[l] = cells[p0][s0][l].result.control_points,
        prev_area[l] = cells[p0][s0][l].result.area_px;
      for (int s = s0 + dir; s >= 0 && s < nz && !active.empty() && !stopped(); s += dir) {
        const auto res = run_slice(*phases[p0], s, snakes_from(active, cps), sp);
        std::vector<int> still;
        for (std::size_t a = 0; a < active.size(); ++a) {
          const int l = active[a];
          Cell c;
          c.result = res[a];
          const Cell& ref = cells[p0][s0][l];
          if (judge(c, ref.result.contrast, ref.result.area_px, prev_area[l],
                    pp.end_contrast_fraction)) {
            still.push_back(l);
            cps[l] = c.result.control_points;
            prev_area[l] = c.result.area_px;
          }
          cells[p0][s][l] = std::move(c);
        }
        active = still;
        tick();
      }
    }
  }
  // 3. phases, per slice in parallel
  if (pp.propagate_phases && np > 1) {
    std::vector<int> slices;
    for (int s = 0; s < nz; ++s)
      for (int l = 0; l < nl; ++l)
        if (cells[p0][s][l].status == "ok") {
          slices.push_back(s);
          break;
        }
    std::mutex err_mu;
    std::string err;
    cathflow::sys::parallel_for(0, static_cast<int>(slices.size()), [&](int si) {
      const int s = slices[si];
      try {
        std::vector<int> active;
        std::vector<std::vector<Point2>> cps(nl);
        std::vector<double> ref_c(nl), ref_a(nl), prev_area(nl);
        for (int l = 0; l < nl; ++l)
          if (cells[p0][s][l].status == "ok") {
            active.push_back(l);
            cps[l] = cells[p0][s][l].result.control_points;
            ref_c[l] = cells[p0][s][l].result.contrast;
            ref_a[l] = prev_area[l] = cells[p0][s][l].result.area_px;
          }
        for (int step = 1; step < np && !stopped(); ++step) {
          const int p = (p0 + step) % np;
          const auto res = run_slice(*phases[p], s, snakes_from(active, cps), sp);
          for (std::size_t a = 0; a < active.size(); ++a) {
            const int l = active[a];
            Cell c;
            c.result = res[a];
            // No growth test between phases: the cycle changes areas smoothly, and an ended
            // structure must be able to come back from the last accepted contour.
            if (judge(c, ref_c[l], ref_a[l], 0, pp.end_phase_contrast_fraction)) {
              cps[l] = c.result.control_points;
              prev_area[l] = c.result.area_px;
            }
            cells[p][s][l] = std::move(c);
          }
          tick();
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lk(err_mu);
        if (err.empty()) err = "slice " + std::to_string(s) + ": " + e.what();
      }
    });
    if (!err.empty()) throw std::runtime_error(err);
  }
  // 4. Partial volume at the ends of each structure (per phase and label). A slab that the
  // structure fills over a fraction f of its depth shows f times the full contrast between inside
  // and the band outside (partial-volume mixing along the slab is linear, and whatever lies
  // beyond the structure's end adds the same to inside and band). So:
  //   fill of an accepted slab = its raw contrast / the highest raw contrast among the accepted
  //   slabs of that label within two slices of it (its fully filled neighbours), at most 1;
  //   beyond each end (the first slab past the outermost accepted slice), the snake converged
  //   there (the ended cell, or a probe snake started like any neighbour) gives the fill of that
  //   slab the same way against the end's reference, at most the end slab's own fill, and its
  //   area, at most the end contour's (a structure tapers towards its ends), times the fill and
  //   the slice spacing is the volume the stack does not hold. A flagged snake there, or one with
  //   no positive contrast, counts 0.
  if (pp.partial_volume) {
    const double spacing = norm(g.index_to_patient.transform_vector({0, 0, 1}));
    struct Probe {
      int p, s, l, b, dir;
    };
    std::vector<Probe> probes;
    std::vector<std::vector<double>> ref(np, std::vector<double>(nz * nl, 0));
    for (int p = 0; p < np; ++p)
      for (int l = 0; l < nl; ++l) {
        int lo = -1, hi = -1;
        for (int s = 0; s < nz; ++s) {
          Cell& c = cells[p][s][l];
          if (c.status != "ok") continue;
          if (lo < 0) lo = s;
          hi = s;
          double best = 0;
          for (int t = std::max(0, s - 2); t <= std::min(nz - 1, s + 2); ++t)
            if (cells[p][t][l].status == "ok")
              best = std::max(best, raw_contrast(cells[p][t][l].result));
          ref[p][s * nl + l] = best;
          const double rc = raw_contrast(c.result);
          c.fill = best > 0 ? std::clamp(rc / best, 0.0, 1.0) : -1;
        }
        if (lo < 0) continue;
        if (lo - 1 >= 0) probes.push_back({p, lo, l, lo - 1, -1});
        if (hi + 1 < nz) probes.push_back({p, hi, l, hi + 1, +1});
      }
    std::mutex err_mu;
    std::string err;
    std::vector<double> vol(probes.size(), 0);
    std::vector<std::string> why(probes.size());
    cathflow::sys::parallel_for(0, static_cast<int>(probes.size()), [&](int i) {
      const Probe& q = probes[i];
      const Cell& end = cells[q.p][q.s][q.l];
      const Cell& beyond = cells[q.p][q.b][q.l];
      try {
        SnakeResult r;
        if (beyond.status == "flagged") {
          why[i] = "slice " + std::to_string(q.b) + " flagged: no partial volume counted there";
          return;
        }
        if (!beyond.status.empty()) {
          r = beyond.result;  // the ended snake
        } else {
          if (stopped()) return;
          std::vector<std::vector<Point2>> cps(nl);
          cps[q.l] = end.result.control_points;
          r = run_slice(*phases[q.p], q.b, snakes_from({q.l}, cps), sp)[0];
          if (r.flagged()) {
            why[i] = "partial-volume probe on slice " + std::to_string(q.b) + " " + r.note +
                     ": none counted there";
            return;
          }
        }
        const double c_ref = ref[q.p][q.s * nl + q.l];
        const double rc = raw_contrast(r);
        if (!(c_ref > 0) || !(rc > 0)) return;
        // A structure tapers towards its end: the slab beyond is filled no more than the end
        // slab (this also keeps a bright neighbour structure there, e.g. an atrium above the
        // base, from counting as this one).
        const double f = std::min({1.0, rc / c_ref, end.fill >= 0 ? end.fill : 1.0});
        const double a = std::min(std::abs(r.area_px), std::abs(end.result.area_px)) * px_area;
        vol[i] = f * a * spacing;
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lk(err_mu);
        if (err.empty())
          err = "partial-volume probe on slice " + std::to_string(q.b) + ", phase " +
                std::to_string(q.p) + ": " + e.what();
      }
    });
    if (!err.empty()) throw std::runtime_error(err);
    for (std::size_t i = 0; i < probes.size(); ++i) {
      Cell& end = cells[probes[i].p][probes[i].s][probes[i].l];
      (probes[i].dir < 0 ? end.pv_below : end.pv_above) = vol[i];
      if (!why[i].empty()) end.pv_note += (end.pv_note.empty() ? "" : "; ") + why[i];
    }
  }
  // Assemble.
  PropagationResult out;
  out.diagnostics = nlohmann::ordered_json::object();
  out.diagnostics["format"] = "cathflow-snake-diagnostics";
  out.diagnostics["version"] = 1;
  out.diagnostics["start"] = {{"slice", s0}, {"phase", p0}};
  auto entries = nlohmann::ordered_json::array();
  for (int p = 0; p < np; ++p) {
    ContourStack st;
    st.phase_index = p;
    st.phase_count = phases[p]->cine.phase_count > 0 ? phases[p]->cine.phase_count : np;
    st.trigger_time_ms = phases[p]->cine.trigger_time_ms;
    st.nominal_interval_ms = phases[p]->cine.nominal_interval_ms;
    for (int s = 0; s < nz; ++s) {
      ContourSlice cs = empty_contour_slice(g, s);
      for (int l = 0; l < nl; ++l) {
        const Cell& c = cells[p][s][l];
        if (c.status.empty()) continue;  // never reached
        nlohmann::ordered_json e;
        e["phase"] = p;
        e["slice"] = s;
        e["label"] = labels[l];
        e["status"] = c.status;
        e["converged"] = c.result.converged;
        e["iterations"] = c.result.iterations;
        e["energy"] = std::isfinite(c.result.energy) ? c.result.energy : 0.0;
        e["contrast"] = c.result.contrast;
        e["area_mm2"] = c.result.area_px * px_area;
        e["mean_inside"] = c.result.mean_inside;
        e["mean_band"] = c.result.mean_band;
        if (c.status == "ok" && pp.partial_volume) {
          e["fill_fraction"] = c.fill;
          if (c.pv_below > 0) e["partial_volume_below_mm3"] = c.pv_below;
          if (c.pv_above > 0) e["partial_volume_above_mm3"] = c.pv_above;
        }
        e["note"] = c.reason.empty() ? c.result.note : c.reason;
        if (!c.pv_note.empty())
          e["note"] = e["note"].get<std::string>() +
                      (e["note"].get<std::string>().empty() ? "" : "; ") + c.pv_note;
        entries.push_back(std::move(e));
        if (c.status == "flagged") ++out.flagged;
        if (c.status == "ended") ++out.ended;
        if (c.present && !c.result.converged) ++out.not_converged;
        if (c.present) {
          Contour ct = to_contour(g, s, c.result, px_area);
          if (c.status == "ok") {
            ct.fill_fraction = c.fill;
            ct.partial_volume_below_mm3 = c.pv_below;
            ct.partial_volume_above_mm3 = c.pv_above;
          }
          cs.contours.push_back(std::move(ct));
        }
      }
      if (!cs.contours.empty()) st.slices.push_back(std::move(cs));
    }
    out.stacks.push_back(std::move(st));
  }
  out.diagnostics["summary"] = {
      {"flagged", out.flagged}, {"ended", out.ended}, {"not_converged", out.not_converged}};
  out.diagnostics["entries"] = std::move(entries);
  return out;
}

}  // namespace cathflow::snake
