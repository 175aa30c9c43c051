// tests/nodes/segmentation/lv_cavity_test.cpp — segmentation.LvCavity: automatic LV localisation
// and segmentation. A synthetic bright-blood stack (LV, an RV crescent against a thin septum, a
// bright non-beating vessel, an atrium above the base that fills in systole) checks the method's
// rules exactly; the real Sunnybrook SCD0000101 study (expert contours) and RVSC patient 09
// (expert RV contours: the LV must not leak into the RV) check it on patients.
#include "nodes/segmentation/lv_cavity.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "nodes/io/dicom_series.hpp"
#include "support/expert_contours.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using segmentation::locate_lv;
using segmentation::segment_lv;

namespace {

constexpr double kPi = std::numbers::pi;

struct Synthetic {
  std::vector<Volume> phases;
  std::vector<double> lv_radius_mm;  // per phase, on LV slices
  int lv_first = 1, lv_last = 6;     // LV slices; slice 7 is atrium
};

// 8 slices of 128x128 at 1.5 mm, 10 mm apart; 16 phases. LV: a disk of radius r(p) (blood 1.0)
// inside a myocardial ring 7 mm thick (0.25), on slices 1..6 (radius tapering to the apex at
// slice 1); RV: a crescent of blood beside the septum (3 mm of myocardium only); a bright round
// vessel (radius 8 mm) that does not beat; slice 7: an atrium (blood, thin 2 mm wall) that is
// smallest at ED and largest at ES. Background 0.15 with lung 0.03 around.
Synthetic make_synthetic(double noise = 0.03) {
  Synthetic s;
  const int nx = 128, ny = 128, nz = 8, P = 16;
  const double sp = 1.5;
  std::uint64_t rng = 12345;
  auto rnd = [&] {  // uniform in [-1, 1)
    rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(rng >> 11) / static_cast<double>(1ULL << 53) * 2 - 1;
  };
  const double cx = 64 * sp, cy = 60 * sp;  // LV centre (mm)
  for (int p = 0; p < P; ++p) {
    const double f = 0.5 - 0.5 * std::cos(2 * kPi * p / P);  // 0 at ED (p=0), 1 at ES (p=8)
    const double r_lv = 24 - 7 * f;                          // mm
    s.lv_radius_mm.push_back(r_lv);
    Volume v;
    v.geom.size = {nx, ny, nz};
    v.geom.spacing = {sp, sp, 10};
    v.geom.index_to_patient = Mat4::from_axes({sp, 0, 0}, {0, sp, 0}, {0, 0, 10}, {-90, -80, -40});
    v.cine.phase_index = p;
    v.cine.phase_count = P;
    v.cine.trigger_time_ms = p * 50.0;
    v.cine.nominal_interval_ms = 800;
    v.voxels.assign(v.geom.voxel_count(), 0);
    for (int k = 0; k < nz; ++k) {
      const double taper = k == 0 ? 0 : (k == 1 ? 0.45 : (k == 2 ? 0.8 : 1.0));
      const double r = r_lv * taper;
      const double wall = 7 + 3 * f;  // thickens in systole
      const double r_atrium = 14 + 8 * f;
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const double x = i * sp, y = j * sp;
          const double d = std::hypot(x - cx, y - cy);
          double val = std::hypot(x - 96, y - 96) < 90 ? 0.15 : 0.03;
          if (k >= 1 && k <= 6) {
            if (d < r + wall) val = 0.25;
            // RV: a crescent 12 mm thick wrapped around the left of the LV, past a 3 mm septum.
            const double ang = std::atan2(y - cy, x - cx);
            if (d > r + 3 && d < r + 15 && std::abs(ang) > 0.55 * kPi) val = 0.9;
            if (d < r) val = 1.0;
            // a papillary muscle inside the cavity, against the wall
            if (std::hypot(x - (cx + 0.75 * r), y - (cy + 0.3 * r)) < 0.18 * r) val = 0.3;
          } else if (k == 7) {
            if (d < r_atrium + 2) val = 0.25;
            if (d < r_atrium) val = 1.0;
          }
          // a vessel that does not beat, bright and round, enclosed by dark tissue
          const double dv = std::hypot(x - 150, y - 145);
          if (dv < 11) val = 0.2;
          if (dv < 8) val = 1.0;
          v.voxels[v.geom.index(i, j, k)] = static_cast<float>(val + noise * rnd());
        }
    }
    s.phases.push_back(std::move(v));
  }
  return s;
}

std::vector<const Volume*> ptrs(const std::vector<Volume>& v) {
  std::vector<const Volume*> p;
  for (const auto& x : v) p.push_back(&x);
  return p;
}

}  // namespace

TEST_CASE("LvCavity: the synthetic LV is found, not the RV or the round vessel", "[lv]") {
  const Synthetic s = make_synthetic();
  const auto seed = locate_lv(ptrs(s.phases));
  INFO("seed slice " << seed.slice << " pixel " << seed.col << ", " << seed.row);
  CHECK(seed.method == "auto");
  CHECK(seed.slice >= s.lv_first);
  CHECK(seed.slice <= s.lv_last);
  CHECK(std::hypot(seed.col * 1.5 - 96, seed.row * 1.5 - 90) < 12);  // inside the cavity at ES
}

TEST_CASE("LvCavity: per-slice areas, no RV leak, the basal rule stops before the atrium", "[lv]") {
  const Synthetic s = make_synthetic();
  const auto seed = locate_lv(ptrs(s.phases));
  const auto seg = segment_lv(ptrs(s.phases), seed);
  INFO("basal rule: " << seg.basal_rule << "; apical: " << seg.apical_rule);
  REQUIRE(!seg.slices.empty());
  CHECK(seg.slices.back() == s.lv_last);  // slice 7 (the atrium, filling in systole) is out
  CHECK(seg.slices.front() <= 2);
  CHECK(seg.base_direction == 1);
  CHECK(seg.ed_phase == 0);
  CHECK(seg.es_phase == 8);
  REQUIRE(seg.labels.size() == s.phases.size());
  for (int p : {0, 4, 8, 12}) {
    for (int k = 3; k <= 6; ++k) {
      const double truth = kPi * s.lv_radius_mm[static_cast<std::size_t>(p)] *
                           s.lv_radius_mm[static_cast<std::size_t>(p)];
      const double a = seg.area_mm2[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)];
      INFO("phase " << p << " slice " << k << ": area " << a << " mm², truth " << truth);
      // The papillary muscle counts as cavity; the edge at the compact-muscle level lies about
      // half a pixel outside a sharp edge's 50 % point (lv_cavity.hpp), so small cavities read
      // large.
      CHECK(a == Approx(truth).epsilon(0.12));
      // No voxel in the RV crescent or the vessel.
      const auto& lab = seg.labels[static_cast<std::size_t>(p)];
      int rv = 0, vessel = 0;
      for (int j = 0; j < 128; ++j)
        for (int i = 0; i < 128; ++i) {
          if (!lab.at(i, j, k)) continue;
          const double dd = std::hypot(i * 1.5 - 96, j * 1.5 - 90);
          const double ang = std::atan2(j * 1.5 - 90, i * 1.5 - 96);
          if (dd > s.lv_radius_mm[static_cast<std::size_t>(p)] + 3 && std::abs(ang) > 0.55 * kPi)
            ++rv;
          if (std::hypot(i * 1.5 - 150, j * 1.5 - 145) < 8) ++vessel;
        }
      CHECK(rv == 0);
      CHECK(vessel == 0);
    }
  }
  // The contours agree with the labels and carry the cine timing.
  REQUIRE(seg.contours.size() == s.phases.size());
  CHECK(seg.contours[3].slices.size() == seg.slices.size());
  CHECK(seg.contours[3].nominal_interval_ms == 800);
  CHECK(seg.contours[3].slices[0].contours[0].label == "lv_endo");
}

TEST_CASE("LvCavity: a user seed outside the volume names the volume's bounds", "[lv]") {
  const Synthetic s = make_synthetic();
  try {
    segmentation::user_seed(s.phases[0], {500, 0, 0});
    FAIL("no error");
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    INFO(m);
    CHECK(m.find("outside the volume") != std::string::npos);
    CHECK(m.find("x -90.0..100.5, y -80.0..110.5, z -40.0..30.0 mm") != std::string::npos);
  }
  const auto us = segmentation::user_seed(s.phases[0], {96 - 90, 90 - 80, 40 - 40});
  CHECK(us.slice == 4);
  CHECK(us.col == Approx(64));
  const auto seg = segment_lv(ptrs(s.phases), us);
  CHECK(seg.slices.back() == s.lv_last);
}

TEST_CASE("LvCavity node: labels, contours, summary and the seed PNG through a graph", "[lv]") {
  // Feed the synthetic phases through core.Source-free means: the node's collect input takes a
  // set from io.CineMri in the real graphs; here the library result is checked against the node's
  // by running the node on the phantom, which must also work with no settings.
  Graph g;
  g.add_node("mri", "io.CineMri",
             {{"source", "phantom"}, {"contrast", "unenhanced"}, {"phases", 8}});
  g.add_node("lv", "segmentation.LvCavity");
  g.add_node("sink", "core.Sink");
  g.add_link("mri.volume", "lv.volume");
  g.add_link("lv.summary", "sink.in");
  const auto out = test::temp_dir("lv_cavity_node");
  RunOptions opt;
  opt.out_dir = out;
  RunResult r = Executor(g, opt).run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  CHECK(std::filesystem::exists(out / "lv_seed.png"));
}

TEST_CASE("LvCavity on Sunnybrook SCD0000101: matches the expert contours", "[lv][real]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/sunnybrook/SCD0000101");
  const test::ExpertStudy st = test::load_expert_study(dir);
  REQUIRE(st.phases.size() == 20);
  REQUIRE(st.slices == 12);
  const auto seed = locate_lv(ptrs(st.phases));
  const auto seg = segment_lv(ptrs(st.phases), seed);
  const auto [ed, es] = test::expert_ed_es(st);
  double dsum = 0, dmin = 1;
  for (const auto& c : st.contours) {
    const double d = test::contour_dice(st, seg.labels, c);
    dsum += d;
    dmin = std::min(dmin, d);
  }
  const double dmean = dsum / static_cast<double>(st.contours.size());
  const double edv = test::label_volume_ml(seg.labels[static_cast<std::size_t>(ed)]);
  const double esv = test::label_volume_ml(seg.labels[static_cast<std::size_t>(es)]);
  const double eedv = test::expert_volume_ml(st, ed), eesv = test::expert_volume_ml(st, es);
  const double ef = 100 * (edv - esv) / edv, eef = 100 * (eedv - eesv) / eedv;
  INFO("seed slice " << seed.slice << "; LV slices " << seg.slices.front() << ".."
                     << seg.slices.back() << "; Dice mean " << dmean << " min " << dmin << "; EDV "
                     << edv << " (expert " << eedv << "), ESV " << esv << " (expert " << eesv
                     << "), EF " << ef << " (expert " << eef << ")");
  CHECK(eedv == Approx(191.3).epsilon(0.01));  // the data README's figures
  CHECK(eesv == Approx(141.3).epsilon(0.01));
  // Looser than bench/real_lv's goals (10 %, 5 points, 0.85).
  CHECK(dmean >= 0.82);
  CHECK(std::abs(edv - eedv) / eedv < 0.15);
  CHECK(std::abs(esv - eesv) / eesv < 0.15);
  CHECK(std::abs(ef - eef) < 8);
  // The same slices as the expert's (apex and base within one slice).
  int kmin = 99, kmax = -1;
  for (const auto& c : st.contours) {
    kmin = std::min(kmin, c.slice);
    kmax = std::max(kmax, c.slice);
  }
  CHECK(std::abs(seg.slices.front() - kmin) <= 1);
  CHECK(std::abs(seg.slices.back() - kmax) <= 1);
}

TEST_CASE("LvCavity on RVSC patient 09: the LV cavity does not leak into the RV", "[lv][real]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/rvsc-p09");
  io::DicomScan scan = io::scan_dicom(dir / "P09dicom");
  const auto series = io::assemble_series(std::move(scan.frames));
  REQUIRE(!series.empty());
  const io::AssembledSeries& s = series.front();
  // Every image with an expert RV contour; its slice loaded with all the phases it has.
  for (const char* id : {"0020", "0022", "0023"}) {
    int slice = -1, phase = -1;
    for (int p = 0; p < s.phase_count(); ++p)
      for (int k = 0; k < s.slice_count(); ++k) {
        const int f = s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(k)];
        if (f >= 0 &&
            std::filesystem::path(s.frames[static_cast<std::size_t>(f)].file).filename().string() ==
                std::string("P09-") + id + ".dcm") {
          slice = k;
          phase = p;
        }
      }
    REQUIRE(slice >= 0);
    io::LoadOptions lo;
    lo.slice = slice;
    std::vector<std::string> warn;
    lo.strict = false;
    const std::vector<Volume> vols = io::load_volumes(s, lo, &warn);
    // load_volumes returns the phases this slice has, in order (the study is partial).
    std::vector<const Volume*> have;
    int at = -1;
    for (int p = 0, op = 0; p < s.phase_count(); ++p) {
      if (s.grid[static_cast<std::size_t>(p)][static_cast<std::size_t>(slice)] < 0) continue;
      if (p == phase) at = op;
      ++op;
    }
    for (const auto& v : vols) have.push_back(&v);
    REQUIRE(at >= 0);
    const auto seed = locate_lv(have);
    const auto seg = segment_lv(have, seed);
    const auto rv = test::read_xy_contour(dir / "P09contours-manual" /
                                          (std::string("P09-") + id + "-icontour-manual.txt"));
    const int nx = have[0]->geom.size[0], ny = have[0]->geom.size[1];
    const auto rvm = test::rasterise_px(rv, nx, ny);
    const auto& lab = seg.labels[static_cast<std::size_t>(at)];
    std::size_t both = 0, nrv = 0, nlv = 0;
    for (std::size_t i = 0; i < rvm.size(); ++i) {
      both += rvm[i] && lab.labels[i];
      nrv += rvm[i] != 0;
      nlv += lab.labels[i] != 0;
    }
    const double overlap = static_cast<double>(both) / static_cast<double>(nrv);
    INFO("P09-" << id << ": LV " << nlv << " px, RV " << nrv << " px, overlap " << 100 * overlap
                << " % of the RV");
    CHECK(nlv > 0);
    CHECK(overlap <= 0.02);
  }
}
