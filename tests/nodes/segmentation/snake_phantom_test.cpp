// tests/nodes/segmentation/snake_phantom_test.cpp — accuracy of the snake propagation on the
// unenhanced phantom (core/phantom render_phase, the same pixels io.Phantom writes as DICOM):
// from a circle of half the true radius inside the LV on the middle slice at phase 0, every
// slice and phase the LV blood pool is on must reach Dice >= 0.95 and a mean contour distance
// <= 1 pixel against the truth, and no contour may be accepted where it is not on.
//
// The truth of a slice is the blood pool as its 8 mm slab shows it (lv_slab_truth in
// snake_phantom.hpp): the pixels where the blood pool fills at least half of the slab's depth.
// Inside the pool's z range that is the section at the slab centre; at the apex cap and the base
// plane it is the partial-volume region the image holds. The structure IS ON a slice and phase
// when (1) that region is not empty (the pool fills at least half the slab on its long axis) and
// (2) its area is at least end_area_fraction (0.15) of the start slice's at that phase — the
// propagation's own documented end-of-structure rule, applied to the truth (it removes the apical
// slab where only a faint partial-volume cap of about 100 mm^2 is left).
// One ambiguity is allowed and counted: a slab that the base plane cuts with an axis fill within
// 0.5 +- 0.05 (the base plane within 0.4 mm of the slab centre; measured: phase 6 slice 9 at
// 0.502 and phase 13 slice 10 at 0.491) may be present or absent — the contrast rule that ends a
// structure between phases cannot place the base plane closer than that. A contour accepted
// there is scored when the truth has one.
#include "snake_phantom.hpp"

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>

#include "core/phantom/phantom_image.hpp"
#include "nodes/segmentation/snake_propagation.hpp"
#include "snake_synthetic.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::snake;
namespace st = cathflow::snake::test;

TEST_CASE("unenhanced phantom: LV endocardium over all slices and phases", "[snake][phantom]") {
  phantom::PhantomOptions po;
  po.contrast = "unenhanced";
  const phantom::HeartModel model(po);
  std::vector<std::shared_ptr<const Volume>> vols;
  for (int p = 0; p < model.phase_count(); ++p)
    vols.push_back(std::make_shared<Volume>(phantom::render_phase(model, p)));
  const VolumeGeometry g = model.geometry();
  const int nz = g.size[2], k0 = nz / 2;
  const auto truth0 = st::lv_truth_polygon(model, 0, k0);
  REQUIRE(truth0);
  auto init = std::make_shared<ContourStack>();
  init->phase_index = 0;
  ContourSlice cs = empty_contour_slice(g, k0);
  Contour c;
  c.label = "lv_endo";
  for (const auto& q : st::half_radius_circle(*truth0))
    c.samples.push_back(pixel_to_patient(g, k0, q));
  cs.contours.push_back(c);
  init->slices.push_back(cs);
  const auto t0 = std::chrono::steady_clock::now();
  const PropagationResult res = propagate_snakes(vols, {init}, SnakeParams{}, PropagationParams{});
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  REQUIRE(static_cast<int>(res.stacks.size()) == model.phase_count());
  double worst_dice = 1, worst_mcd = 0, sum_dice = 0;
  int scored = 0, missed = 0, spurious = 0, cut = 0, ambiguous = 0;
  const double end_area = PropagationParams{}.end_area_fraction;
  for (int p = 0; p < model.phase_count(); ++p) {
    CHECK(res.stacks[p].phase_index == p);
    REQUIRE(st::lv_slab_truth(model, p, k0));
    for (int k = 0; k < nz; ++k) {
      const st::SlabClass sc = st::classify_slab(model, p, k, k0, end_area);
      const auto& truth = sc.truth;
      const bool on = sc.on, knife_edge = sc.knife_edge;
      const double zc =
          model.to_heart(g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)})).z;
      const bool at_base = zc + 0.5 * g.spacing[2] > model.shape(p).base_z;
      const Contour* found = nullptr;
      for (const auto& sl : res.stacks[p].slices)
        if (sl.slice_index == k)
          for (const auto& ct : sl.contours)
            if (ct.label == "lv_endo" && !ct.flagged) found = &ct;
      INFO("phase " << p << " slice " << k << ": axis fill " << st::lv_axis_fill(model, p, k)
                    << (on ? " (on)" : " (not on)") << (knife_edge ? ", base knife edge" : ""));
      if (knife_edge && !truth) {  // fill in (0.45, 0.5): either answer is accepted
        if (found) ++ambiguous;
        continue;
      }
      if (!on) {
        // Not on this slice: nothing may be accepted there.
        if (found) ++spurious;
        CHECK_FALSE(found);
        continue;
      }
      if (!found) {
        if (knife_edge) {  // fill in [0.5, 0.55): either answer is accepted
          ++ambiguous;
          continue;
        }
        ++missed;
        CHECK(found);
        continue;
      }
      if (truth->rho < truth->centre_rho - 1e-9 || at_base) ++cut;
      std::vector<Point2> px;
      for (const auto& q : found->samples) px.push_back(patient_to_pixel(g, k, q, "snake sample"));
      const double d = st::dice(px, truth->inside, g.size[0], g.size[1], truth->box);
      const double mcd = st::mean_contour_distance(px, truth->polygon);
      INFO("Dice " << d << " mean contour distance " << mcd << " px; truth level " << truth->rho
                   << " (slab centre section " << truth->centre_rho << ")");
      CHECK(d >= 0.95);
      CHECK(mcd <= 1.0);
      CHECK(found->converged);
      worst_dice = std::min(worst_dice, d);
      worst_mcd = std::max(worst_mcd, mcd);
      sum_dice += d;
      ++scored;
    }
  }
  std::printf(
      "phantom (unenhanced, %d phases x %d slices): %d slice-phases scored (%d of them apex/base "
      "partial-volume slabs), %d missed, %d spurious, %d base knife-edge slabs decided the other "
      "way; Dice worst %.4f mean %.4f; mean contour distance worst %.3f px; flagged %d ended %d; "
      "propagation %.2f s\n",
      model.phase_count(), nz, scored, cut, missed, spurious, ambiguous, worst_dice,
      scored ? sum_dice / scored : 0.0, worst_mcd, res.flagged, res.ended, secs);
  CHECK(scored >= 5 * model.phase_count());
  // The diagnostics name every slice/phase reached.
  CHECK(res.diagnostics["entries"].size() >= static_cast<std::size_t>(scored));
  CHECK(res.diagnostics["start"]["slice"] == k0);
}
