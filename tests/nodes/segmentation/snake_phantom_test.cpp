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
// when that region is not empty (the pool fills at least half the slab on its long axis), except
// in the apex-tip slab (the pool's apex lies inside the slab's depth): there the slab holds a
// dome of blood whose depth falls smoothly to 0 at its rim, the image's edge is that rim and the
// half-depth line is no edge, so no 2-D contour is defined (classify_slab); its blood is scored
// by volume instead (below). The snakes may keep or drop a contour there.
// One ambiguity is allowed and counted: a slab that the base plane cuts with an axis fill within
// 0.5 +- 0.05 (the base plane within 0.4 mm of the slab centre; measured: phase 6 slice 9 at
// 0.502 and phase 13 slice 10 at 0.491) may be present or absent — the truth's half-depth rule
// flips between the whole section and nothing there while the image shows the same region at
// about half contrast. A contour accepted there is scored when the truth has one.
// Partial volume: on every third phase, the end slabs' fill fractions and the volume past each
// end that the contours carry are checked against the phantom's own partial-volume fractions.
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
  int scored = 0, missed = 0, spurious = 0, cut = 0, ambiguous = 0, tips = 0;
  for (int p = 0; p < model.phase_count(); ++p) {
    CHECK(res.stacks[p].phase_index == p);
    REQUIRE(st::lv_slab_truth(model, p, k0));
    for (int k = 0; k < nz; ++k) {
      const st::SlabClass sc = st::classify_slab(model, p, k);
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
      if (sc.apex_tip) {  // no 2-D contour defined: scored by volume below
        ++tips;
        continue;
      }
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
      "way, %d apex-tip slabs scored by volume; Dice worst %.4f mean %.4f; mean contour distance "
      "worst %.3f px; flagged %d ended %d; propagation %.2f s\n",
      model.phase_count(), nz, scored, cut, missed, spurious, ambiguous, tips, worst_dice,
      scored ? sum_dice / scored : 0.0, worst_mcd, res.flagged, res.ended, secs);
  CHECK(scored >= 5 * model.phase_count());
  // The diagnostics name every slice/phase reached.
  CHECK(res.diagnostics["entries"].size() >= static_cast<std::size_t>(scored));
  CHECK(res.diagnostics["start"]["slice"] == k0);

  // Partial volume at the ends, against the phantom's noise-free voxel fractions: per end, the
  // blood the end contour's slab and the slab beyond hold (truth) against what the contours
  // carry: fill x area x spacing of the end slab plus the volume beyond. Without the estimate the
  // method of disks counts the end slab as full and the slab beyond as empty.
  const double px_area = g.spacing[0] * g.spacing[1], h = g.spacing[2];
  double worst_end = 0, worst_end_plain = 0, worst_total = 0, worst_total_plain = 0;
  for (int p = 0; p < model.phase_count(); p += 3) {
    const std::vector<double> slab = st::lv_slab_volumes_mm3(model, p);
    std::vector<std::pair<int, const Contour*>> cs;
    for (const auto& sl : res.stacks[p].slices)
      for (const auto& ct : sl.contours)
        if (ct.label == "lv_endo" && !ct.flagged) cs.emplace_back(sl.slice_index, &ct);
    REQUIRE(cs.size() >= 2);
    std::sort(cs.begin(), cs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    auto area_mm2 = [&](int k, const Contour& ct) {
      std::vector<Point2> px;
      for (const auto& q : ct.samples) px.push_back(patient_to_pixel(g, k, q, "sample"));
      return std::abs(signed_area(px)) * px_area;
    };
    double disks = 0, corrected = 0;
    for (const auto& [k, ct] : cs) {
      INFO("phase " << p << " slice " << k);
      REQUIRE(ct->fill_fraction >= 0);
      CHECK(ct->fill_fraction <= 1);
      disks += area_mm2(k, *ct) * h;
      corrected += area_mm2(k, *ct) * h;
    }
    for (int end = 0; end < 2; ++end) {
      const auto& [k, ct] = end == 0 ? cs.front() : cs.back();
      const int beyond = end == 0 ? k - 1 : k + 1;
      const double a = area_mm2(k, *ct);
      const double pv = end == 0 ? ct->partial_volume_below_mm3 : ct->partial_volume_above_mm3;
      const double est = ct->fill_fraction * a * h + pv, plain = a * h;
      const double truth = slab[k] + (beyond >= 0 && beyond < nz ? slab[beyond] : 0.0);
      corrected += est - plain;
      INFO("phase " << p << (end == 0 ? " apex" : " base") << " end slice " << k << ": fill "
                    << ct->fill_fraction << ", beyond " << pv / 1000 << " ml; estimate "
                    << est / 1000 << " ml, method of disks " << plain / 1000 << " ml, truth "
                    << truth / 1000 << " ml");
      // Within 1.5 ml (the volume of some 10 % of a full mid-ventricular slab).
      CHECK(std::abs(est - truth) <= 1500);
      worst_end = std::max(worst_end, std::abs(est - truth));
      worst_end_plain = std::max(worst_end_plain, std::abs(plain - truth));
    }
    const double tv = model.lv_volume_ml(p) * 1000;
    INFO("phase " << p << ": corrected disks " << corrected / 1000 << " ml, plain " << disks / 1000
                  << " ml, truth " << tv / 1000 << " ml");
    CHECK(std::abs(corrected / tv - 1) <= 0.03);
    worst_total = std::max(worst_total, std::abs(corrected / tv - 1));
    worst_total_plain = std::max(worst_total_plain, std::abs(disks / tv - 1));
  }
  // Off: no estimate is carried (the surface then falls back to its fixed end thickness), and
  // the contours are the same.
  PropagationParams off;
  off.partial_volume = false;
  const PropagationResult res_off = propagate_snakes(vols, {init}, SnakeParams{}, off);
  REQUIRE(res_off.stacks.size() == res.stacks.size());
  for (std::size_t p = 0; p < res_off.stacks.size(); ++p) {
    REQUIRE(res_off.stacks[p].slices.size() == res.stacks[p].slices.size());
    for (std::size_t i = 0; i < res_off.stacks[p].slices.size(); ++i)
      for (std::size_t c = 0; c < res_off.stacks[p].slices[i].contours.size(); ++c) {
        const Contour& a = res_off.stacks[p].slices[i].contours[c];
        CHECK(a.fill_fraction == -1);
        CHECK(a.partial_volume_below_mm3 == 0);
        CHECK(a.partial_volume_above_mm3 == 0);
        CHECK(a.samples == res.stacks[p].slices[i].contours[c].samples);
      }
  }
  std::printf(
      "partial volume at the ends (every 3rd phase): worst end-region error %.2f ml (method of "
      "disks without the estimate %.2f ml); stack volume worst %.2f %% (without %.2f %%)\n",
      worst_end / 1000, worst_end_plain / 1000, 100 * worst_total, 100 * worst_total_plain);
}
