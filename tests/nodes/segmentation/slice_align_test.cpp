// Tests of segmentation.SliceAlign (nodes/segmentation/slice_align.hpp): recovery of the
// patient-realism phantom's per-slice breath-hold shifts, no shift on a phantom without any, the
// node in a graph (the corrected volumes line the truth cavity up again), and what it estimates
// on the real Sunnybrook studies in ../shared/data (skipped when absent).
#include "nodes/segmentation/slice_align.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::phantom;
namespace fs = std::filesystem;

namespace {

// Slices whose end-diastolic slab centre cuts the LV blood pool (not only the outflow tract).
std::vector<int> lv_slices(const HeartModel& m) {
  std::vector<int> ev;
  for (int k = 0; k < m.options().slices; ++k)
    if (m.slice_z(k) < m.shape(0).base_z &&
        HeartModel::cavity_area_mm2(m.shape(0), m.slice_z(k)) > 300)
      ev.push_back(k);
  return ev;
}

// RMS (mm) of estimated minus true shift over `slices`, after removing the mean difference (a
// translation of the whole stack is not observable from the images).
double shift_rms(const HeartModel& m, const segmentation::SliceShifts& s,
                 const std::vector<int>& slices, bool truth_zero = false) {
  double se = 0;
  for (int c = 0; c < 2; ++c) {
    double mean = 0;
    for (int k : slices) mean += s.shift_mm[k][c] - (truth_zero ? 0 : m.slice_shift_mm(k)[c]);
    mean /= slices.size();
    for (int k : slices) {
      const double e = s.shift_mm[k][c] - (truth_zero ? 0 : m.slice_shift_mm(k)[c]) - mean;
      se += e * e;
    }
  }
  return std::sqrt(se / slices.size());
}

std::vector<Volume> render_all(const HeartModel& m) {
  std::vector<Volume> v;
  for (int p = 0; p < m.phase_count(); ++p) v.push_back(render_phase(m, p));
  return v;
}

std::vector<const Volume*> ptrs(const std::vector<Volume>& v) {
  std::vector<const Volume*> p;
  for (const auto& x : v) p.push_back(&x);
  return p;
}

double dice(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double both = 0, na = 0, nb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    both += a[i] && b[i];
    na += a[i] != 0;
    nb += b[i] != 0;
  }
  return 2 * both / (na + nb);
}

}  // namespace

TEST_CASE("SliceAlign recovers the patient phantom's breath-hold shifts within 1 mm RMS",
          "[segmentation][slice_align]") {
  double sum = 0, worst = 0;
  int runs = 0;
  for (const auto& [seed, snr] : {std::pair{1, 20.0}, {2, 20.0}, {3, 10.0}, {4, 40.0}}) {
    PhantomOptions o = PhantomOptions::preset("patient");
    o.contrast = "unenhanced";
    o.seed = static_cast<std::uint64_t>(seed);
    o.snr = snr;
    const HeartModel m(o);
    const auto vols = render_all(m);
    const auto s = segmentation::estimate_slice_shifts(ptrs(vols));
    const auto ev = lv_slices(m);
    REQUIRE(ev.size() >= 7);
    const double rms = shift_rms(m, s, ev), nothing = shift_rms(m, s, ev, true);
    segmentation::SliceShifts zero = s;
    for (auto& v : zero.shift_mm) v = {0, 0};
    const double before = shift_rms(m, zero, ev);
    std::printf(
        "slice align, patient phantom seed %d SNR %g: RMS %.3f mm over %zu LV slices "
        "(uncorrected %.3f mm)\n",
        seed, snr, rms, ev.size(), before);
    INFO("seed " << seed << " snr " << snr << ": " << s.to_json().dump());
    CHECK(rms < 1.2);
    CHECK(rms < 0.4 * before);
    CHECK(nothing > 0);
    sum += rms;
    worst = std::max(worst, rms);
    ++runs;
  }
  std::printf("slice align, patient phantom: mean RMS %.3f mm, worst %.3f mm\n", sum / runs, worst);
  CHECK(sum / runs < 1.0);
}

TEST_CASE("SliceAlign finds no shift where there is none", "[segmentation][slice_align]") {
  PhantomOptions o = PhantomOptions::preset("patient");
  o.contrast = "unenhanced";
  o.slice_shift_mm = 0;
  o.phases = 12;
  const HeartModel m(o);
  const auto vols = render_all(m);
  const auto s = segmentation::estimate_slice_shifts(ptrs(vols));
  const auto ev = lv_slices(m);
  // The residual is the anatomy's own asymmetry (papillary muscles, trabeculae on the free wall).
  CHECK(shift_rms(m, s, ev) < 1.0);
  PhantomOptions simple;
  simple.phases = 12;
  const HeartModel ms(simple);
  const auto vs = render_all(ms);
  const auto ss = segmentation::estimate_slice_shifts(ptrs(vs));
  for (int k : lv_slices(ms)) {
    INFO("slice " << k);
    CHECK(std::hypot(ss.shift_mm[k][0], ss.shift_mm[k][1]) < 0.5);
  }
}

TEST_CASE("segmentation.SliceAlign in a graph re-aligns the truth cavity",
          "[segmentation][slice_align]") {
  const fs::path out = test::temp_dir("slice_align_node");
  Graph g;
  g.add_node("mri", "io.Phantom",
             json{{"realism", "patient"},
                  {"contrast", "unenhanced"},
                  {"phases", 12},
                  {"write_truth", true}});
  g.add_node("align", "segmentation.SliceAlign");
  g.add_node("vols", "core.Sink", json{{"keep_payloads", 100}, {"write", false}});
  g.add_node("shifts", "core.Sink", json{{"keep_payloads", 10}, {"write", false}});
  g.add_link("mri.volume", "align.volume");
  g.add_link("align.volume", "vols.in");
  g.add_link("align.shifts", "shifts.in");
  RunOptions ro;
  ro.out_dir = out;
  Executor ex(g, ro);
  REQUIRE(ex.run().status == RunStatus::Ok);
  auto recs = dynamic_cast<SinkNode*>(ex.node("vols"))->records();
  REQUIRE(recs.size() == 12);
  const auto srec = dynamic_cast<SinkNode*>(ex.node("shifts"))->records();
  REQUIRE(srec.size() == 1);
  const json sj = json::parse(*static_cast<const std::string*>(srec[0].payload));
  CHECK(sj["format"] == "cathflow-slice-shifts");
  REQUIRE(sj["shift_mm"].size() == 12);
  // Apply the node's shifts to the truth's image-frame mask of phase 0: it moves onto the
  // corrected-frame mask (up to the unobservable common translation, which the anchor fixes).
  const json truth = json::parse(test::read_text(out / "truth.json"));
  const HeartModel m = HeartModel::from_truth(truth);
  const VolumeGeometry geom = m.geometry();
  const auto image = mask_from_rle(truth["lv_cavity_masks"]["image"][0], geom);
  const auto corrected = mask_from_rle(truth["lv_cavity_masks"]["corrected"][0], geom);
  segmentation::SliceShifts s;
  for (const auto& v : sj["shift_mm"])
    s.shift_mm.push_back({v[0].get<double>(), v[1].get<double>()});
  // The corrected frame of the truth has every shift removed; the node anchors slice `anchor`,
  // so compare with the truth re-anchored the same way.
  const int anchor = sj["anchor"];
  const auto ta = m.slice_shift_mm(anchor);
  Volume mv;
  mv.geom = geom;
  mv.voxels.assign(image.begin(), image.end());
  segmentation::SliceShifts sa = s;
  for (auto& v : sa.shift_mm) v = {v[0] + ta[0], v[1] + ta[1]};
  const Volume fixed = segmentation::apply_slice_shifts(mv, sa);
  std::vector<std::uint8_t> fm(fixed.voxels.size());
  for (std::size_t i = 0; i < fm.size(); ++i) fm[i] = fixed.voxels[i] >= 0.5f;
  const double d_before = dice(image, corrected), d_after = dice(fm, corrected);
  std::printf(
      "slice align node: truth cavity Dice with the unshifted truth %.3f before, %.3f after\n",
      d_before, d_after);
  CHECK(d_after > d_before + 0.03);
  CHECK(d_after > 0.9);
}

TEST_CASE("SliceAlign on the Sunnybrook studies (real cine SSFP)",
          "[segmentation][slice_align][shared]") {
  for (const char* study : {"SCD0000101", "SCD0000201"}) {
    const std::string rel = std::string("dicom/sunnybrook/") + study + "/dicom";
    CATHFLOW_REQUIRE_SHARED_DATA(dir, rel);
    Graph g;
    g.add_node("mri", "io.DicomSeries", json{{"path", dir.string()}});
    g.add_node("sink", "core.Sink", json{{"keep_payloads", 1000}, {"write", false}});
    g.add_link("mri.volume", "sink.in");
    Executor ex(g, RunOptions{});
    REQUIRE(ex.run().status == RunStatus::Ok);
    auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
    std::sort(recs.begin(), recs.end(), [](const auto& a, const auto& b) { return a.seq < b.seq; });
    std::vector<const Volume*> vols;
    for (const auto& r : recs) vols.push_back(static_cast<const Volume*>(r.payload));
    REQUIRE(vols.size() >= 10);
    for (const char* method : {"centres", "greedy", "pairs"}) {
      segmentation::SliceAlignOptions ao;
      ao.method = std::string(method) == "greedy" ? "centres" : method;
      if (std::string(method) == "greedy") ao.track = "greedy";
      const auto s = segmentation::estimate_slice_shifts(vols, ao);
      double rms = 0, worst = 0;
      std::string line;
      for (std::size_t k = 0; k < s.shift_mm.size(); ++k) {
        const double n = std::hypot(s.shift_mm[k][0], s.shift_mm[k][1]);
        rms += n * n;
        worst = std::max(worst, n);
        char buf[64];
        std::snprintf(buf, sizeof buf, " [%.2f, %.2f]", s.shift_mm[k][0], s.shift_mm[k][1]);
        line += buf;
      }
      rms = std::sqrt(rms / s.shift_mm.size());
      std::string inf;
      for (int k : s.informative) inf += " " + std::to_string(k);
      std::printf(
          "slice align (%s), Sunnybrook %s: %zu phases x %zu slices, anchor %d, "
          "informative%s; shifts (mm, i/j):%s; RMS %.2f mm, largest %.2f mm\n",
          method, study, vols.size(), s.shift_mm.size(), s.anchor, inf.c_str(), line.c_str(), rms,
          worst);
      CHECK(s.shift_mm.size() == static_cast<std::size_t>(vols[0]->geom.size[2]));
      for (const auto& v : s.shift_mm)
        for (double c : v) CHECK(std::isfinite(c));
      // Breath-hold shifts are a few millimetres; larger estimates mean the method lost the LV
      // in some slices (no truth here to say which): reported, not asserted.
      if (worst > 8)
        WARN("Sunnybrook " << study << " (" << method << "): largest estimated shift " << worst
                           << " mm is implausible for breath-hold misalignment");
      CHECK(s.informative.size() >= 5);
    }
  }
}
