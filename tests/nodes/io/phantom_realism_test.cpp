// Tests of the realistic phantom (issue 31): `realism` = simple keeps the phantom bit-identical;
// `patient` has an outflow tract, an atrium beyond a thin valve plane, a thin basal septum,
// papillary muscles inside the cavity, a stomach, coil shading, flow voids, per-slice shifts and
// trigger times — and exact truth for all of it (volumes, masks, positions), through io.Phantom,
// io.CineMri and `cathflow phantom`.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/io/phantom_dicom.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::phantom;
namespace fs = std::filesystem;

namespace {

std::uint64_t fnv_of_phases(const HeartModel& m) {
  std::uint64_t h = 1469598103934665603ull;
  for (int p = 0; p < m.phase_count(); ++p)
    for (float x : render_phase(m, p).voxels) {
      unsigned char b[4];
      std::memcpy(b, &x, 4);
      for (unsigned char c : b) {
        h ^= c;
        h *= 1099511628211ull;
      }
    }
  return h;
}

PhantomOptions patient(int phases = 20) {
  PhantomOptions o = PhantomOptions::preset("patient");
  o.phases = phases;
  return o;
}

// Volume (ml) of {in_lv_cavity} by a regular grid of `h` mm in the heart frame.
double cavity_volume_by_grid(const HeartModel& m, int phase, double h) {
  const PhaseShape& s = m.shape(phase);
  const double r = s.lv_blood.semi_axes.x + 2;
  long n = 0;
  for (double z = -1 + 0.5 * h; z < s.base_z + 25; z += h)
    for (double y = -r + 0.5 * h; y < r + 12; y += h)
      for (double x = -r + 0.5 * h; x < r + 12; x += h)
        n += m.in_lv_cavity(phase, m.to_patient({x, y, z}));
  return n * h * h * h / 1000.0;
}

}  // namespace

TEST_CASE("realism = simple renders the phantom exactly as before issue 31", "[phantom][realism]") {
  // Hashes of the voxels of the pre-realism phantom; the DICOM files of `cathflow phantom` from
  // before and after the change were compared byte for byte as well.
  PhantomOptions o;
  o.phases = 3;
  o.matrix = 64;
  o.slices = 6;
  o.spacing = {4, 4, 12};
  CHECK(o.is_simple());
  CHECK(PhantomOptions::preset("simple").is_simple());
  CHECK_FALSE(o.to_json().contains("realism"));  // truth.json and the UIDs are unchanged too
  CHECK(fnv_of_phases(HeartModel(o)) == 0xbd4767bf45e018d2ull);
  o.contrast = "unenhanced";
  o.oblique = true;
  o.seed = 5;
  CHECK(fnv_of_phases(HeartModel(o)) == 0x6709db7052e14c2eull);
  // Any one feature leaves the simple renderer.
  o.coil_shading = 0.1;
  CHECK_FALSE(o.is_simple());
  CHECK(fnv_of_phases(HeartModel(o)) != 0x6709db7052e14c2eull);
}

TEST_CASE("patient anatomy: LVOT, valve planes, thin basal septum, papillary, stomach",
          "[phantom][realism]") {
  const HeartModel m(patient());
  for (int p : {0, 7, 12}) {
    INFO("phase " << p);
    const PhaseShape& s = m.shape(p);
    // The LVOT is LV cavity, continuous with the blood pool at the base; above the aortic valve
    // it is aorta.
    const Vec3 just_above = s.ao_base + Vec3{0, 0, 0.5};
    CHECK(m.in_lv_cavity(p, m.to_patient(s.ao_base - Vec3{0, 0, 0.5})));
    CHECK(m.in_lv_cavity(p, m.to_patient(just_above)));
    CHECK(m.tissue(p, m.to_patient(just_above)) == Tissue::LvBlood);
    CHECK(m.in_aorta(p, m.aorta_centre(p)));
    CHECK_FALSE(m.in_lv_cavity(p, m.aorta_centre(p)));
    // The LA lies beyond the mitral plane, 2 mm of valve between it and the cavity.
    const Vec3 axis{-8, -4, 0};  // inside the mitral orifice, clear of the aortic wall
    CHECK(m.in_lv_cavity(p, m.to_patient(axis + Vec3{0, 0, s.base_z - 0.1})));
    CHECK(m.tissue(p, m.to_patient(axis + Vec3{0, 0, s.base_z + 1})) == Tissue::Valve);
    CHECK(m.in_la(p, m.to_patient(axis + Vec3{0, 0, s.base_z + 2.1})));
    CHECK(m.in_la(p, m.la_centre(p)));
    CHECK(m.in_rv_blood(p, m.rv_centre(p)));
    // Septum along +x (towards the RV): thick at mid-ventricle, <= 3 mm near the base.
    auto septum = [&](double z) {
      double x = 0;
      while (m.in_lv_cavity(p, m.to_patient({x, 0, z}))) x += 0.01;
      const double x0 = x;
      while (!m.in_rv_blood(p, m.to_patient({x, 0, z})) && x < x0 + 40) x += 0.01;
      return x - x0;
    };
    CHECK(septum(0.3 * s.base_z) > 7.0);
    CHECK(septum(s.base_z - 2) <= 3.0);
    // Papillary muscles: inside the cavity, thicker in systole.
    REQUIRE(s.papillary.size() == 2);
    const Vec3 mid = (s.papillary[0].a + s.papillary[0].b) * 0.5;
    CHECK(m.in_papillary(p, m.to_patient(mid)));
    CHECK(m.in_lv_cavity(p, m.to_patient(mid)));
    CHECK_FALSE(m.in_lv_blood(p, m.to_patient(mid)));
    CHECK(m.tissue(p, m.to_patient(mid)) == Tissue::Papillary);
    // Stomach: a bright structure 5+ mm from the heart.
    CHECK(m.in_extra(m.extra_centre()));
  }
  CHECK(m.shape(7).lv_wall_mm > 1.3 * m.shape(0).lv_wall_mm);  // systolic thickening
  CHECK(m.shape(7).papillary[0].r > m.shape(0).papillary[0].r);
  // The stomach keeps a gap to the heart: no heart tissue within 5 mm of its surface.
  const Ellipsoid stomach = [&] {
    const auto t = m.truth()["realism"]["extra_structure"]["heart_frame"];
    return Ellipsoid{{t["centre"][0], t["centre"][1], t["centre"][2]},
                     {t["semi_axes"][0], t["semi_axes"][1], t["semi_axes"][2]}};
  }();
  int touching = 0;
  for (int p : {0, 7})
    for (double th = 0; th < M_PI; th += M_PI / 24)
      for (double ph = 0; ph < 2 * M_PI; ph += M_PI / 24) {
        const Vec3 q = stomach.centre + Vec3{stomach.semi_axes.x * std::sin(th) * std::cos(ph),
                                             stomach.semi_axes.y * std::sin(th) * std::sin(ph),
                                             stomach.semi_axes.z * std::cos(th)};
        for (double dx : {-1.0, 0.0, 1.0})
          for (double dy : {-1.0, 0.0, 1.0})
            for (double dz : {-1.0, 0.0, 1.0}) {
              const Vec3 d{dx, dy, dz};
              if (norm(d) == 0) continue;
              const Tissue t = m.tissue(p, m.to_patient(q + normalized(d) * 5.0));
              touching += t != Tissue::Extra && t != Tissue::Body && t != Tissue::Air &&
                          t != Tissue::Lung && t != Tissue::Fat;
            }
      }
  CHECK(touching == 0);
}

TEST_CASE("patient truth volumes are exact", "[phantom][realism]") {
  PhantomOptions o = patient();
  o.slices = 14;  // cover the outflow tract at end diastole
  o.hrv = 0;
  const HeartModel m(o);
  for (int p : {0, 7}) {
    INFO("phase " << p);
    const PhaseShape& s = m.shape(p);
    const double ell = truncated_ellipsoid_volume_mm3(s.lv_blood, s.base_z) / 1000;
    CHECK(s.lv_volume_ml == Approx(ell + M_PI * s.ao_radius * s.ao_radius * s.ao_valve_s / 1000));
    CHECK(s.lvot_volume_ml > 1.0);
    // Independent: a 0.4 mm grid of the in_lv_cavity predicate.
    CHECK(cavity_volume_by_grid(m, p, 0.4) == Approx(s.lv_volume_ml).epsilon(0.004));
    // Without heart-rate variability and with full coverage the slabs hold the whole cavity.
    CHECK(m.lv_volume_in_slabs_ml(p) == Approx(s.lv_volume_ml).epsilon(1e-6));
  }
  // The preset: EDV 120-160 ml, a normal EF.
  const HeartModel d(patient());
  double edv = 0, esv = 1e9;
  for (int p = 0; p < d.phase_count(); ++p) {
    edv = std::max(edv, d.lv_volume_ml(p));
    esv = std::min(esv, d.lv_volume_ml(p));
  }
  CHECK(edv > 120);
  CHECK(edv < 160);
  CHECK((edv - esv) / edv > 0.5);
  CHECK((edv - esv) / edv < 0.65);
}

TEST_CASE("patient slices: seeded shifts, own trigger times, masks in both frames",
          "[phantom][realism]") {
  PhantomOptions o = patient(6);
  const HeartModel m(o);
  double largest = 0;
  for (int k = 0; k < o.slices; ++k)
    for (double c : m.slice_shift_mm(k)) {
      CHECK(std::abs(c) <= 4.0);
      largest = std::max(largest, std::abs(c));
    }
  CHECK(largest > 2.0);
  CHECK(HeartModel(o).slice_shift_mm(3) == m.slice_shift_mm(3));  // seeded
  o.seed = 2;
  CHECK(HeartModel(o).slice_shift_mm(3) != m.slice_shift_mm(3));
  // Trigger times: phase 0 at the R wave everywhere, later phases differ between slices.
  std::vector<double> t3;
  for (int k = 0; k < m.options().slices; ++k) {
    CHECK(m.slice_trigger_time_ms(0, k) == 0);
    t3.push_back(m.slice_trigger_time_ms(3, k));
    CHECK(m.slice_rr_ms(k) == Approx(m.nominal_interval_ms()).epsilon(0.11));
  }
  CHECK(*std::max_element(t3.begin(), t3.end()) - *std::min_element(t3.begin(), t3.end()) > 5);

  // The masks: the image-frame mask is the corrected one moved by each slice's shift, and it is
  // the voxel truth of the image (cavity voxels are bright-blood or papillary at their centre,
  // never RV, LA or aorta).
  const int p = 3;
  CavityMasks cm;
  const Volume v = render_phase(m, p, &cm);
  const VolumeGeometry g = v.geom;
  const int nx = g.size[0], ny = g.size[1];
  int agree = 0, total = 0, leaks = 0;
  for (int k = 0; k < g.size[2]; ++k) {
    double ci = 0, cj = 0, n = 0, di = 0, dj = 0, nc = 0;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t idx = g.index(i, j, k);
        if (cm.image[idx]) {
          ci += i;
          cj += j;
          ++n;
          const Vec3 pt = g.to_patient({double(i), double(j), double(k)});
          const Tissue t = m.image_tissue(p, k, pt);
          leaks += t == Tissue::RvBlood || t == Tissue::LaBlood || t == Tissue::AortaBlood;
          agree += m.in_lv_cavity_image(p, k, pt);
          ++total;
        }
        if (cm.corrected[idx]) {
          di += i;
          dj += j;
          ++nc;
        }
      }
    if (n < 30 || nc < 30) continue;
    INFO("slice " << k);
    const auto sh = m.slice_shift_mm(k);
    CHECK((ci / n - di / nc) * g.spacing[0] == Approx(sh[0]).margin(0.35));
    CHECK((cj / n - dj / nc) * g.spacing[1] == Approx(sh[1]).margin(0.35));
  }
  CHECK(leaks == 0);
  CHECK(agree > 0.97 * total);
  // The cavity is brighter than the myocardium in the image, and the papillary muscles darker.
  double cav = 0, pap = 0;
  int ncav = 0, npap = 0;
  for (int k = 0; k < g.size[2]; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec3 pt = g.to_patient({double(i), double(j), double(k)});
        const Tissue t = m.image_tissue(p, k, pt);
        // Voxels whose whole neighbourhood is one tissue (no partial volume).
        bool pure = true;
        for (double d : {-0.5, 0.5})
          pure = pure && m.image_tissue(p, k, g.to_patient({i + d, j + d, k + 0.45 * d})) == t &&
                 m.image_tissue(p, k, g.to_patient({i - d, j + d, k - 0.45 * d})) == t;
        if (!pure) continue;
        if (t == Tissue::LvBlood) cav += v.at(i, j, k), ++ncav;
        if (t == Tissue::Papillary) pap += v.at(i, j, k), ++npap;
      }
  REQUIRE(ncav > 100);
  REQUIRE(npap > 5);
  CHECK(pap / npap < 0.5 * cav / ncav);
}

TEST_CASE("patient artefacts: coil shading, flow voids, partial volume", "[phantom][realism]") {
  PhantomOptions o = patient(20);
  const HeartModel m(o);
  const VolumeGeometry g = m.geometry();
  double lo = 10, hi = 0;
  for (int k = 0; k < g.size[2]; k += 3)
    for (int j = 0; j < g.size[1]; j += 8)
      for (int i = 0; i < g.size[0]; i += 8) {
        const double f = m.coil_field(g.to_patient({double(i), double(j), double(k)}));
        lo = std::min(lo, f);
        hi = std::max(hi, f);
      }
  CHECK(lo >= 0.7 - 1e-9);
  CHECK(hi <= 1.3 + 1e-9);
  CHECK(hi - lo > 0.3);
  // Flow voids: the aortic root (truth region) is darker in systole with flow_voids than without.
  const int sys = 3;
  REQUIRE(m.shape(sys).aortic_valve_open);
  REQUIRE(m.shape(sys).flow_void > 0.5);
  PhantomOptions off = o;
  off.flow_voids = 0;
  const HeartModel m0(off);
  const Volume a = render_phase(m, sys), b = render_phase(m0, sys);
  double sa = 0, sb = 0;
  int n = 0;
  const Vec3 c = m.aortic_valve_centre(sys);
  for (int k = 0; k < g.size[2]; ++k)
    for (int j = 0; j < g.size[1]; ++j)
      for (int i = 0; i < g.size[0]; ++i) {
        const Vec3 pt = g.to_patient({double(i), double(j), double(k)});
        if (norm(pt - m.slice_shift_vector(k) - c) > 6) continue;
        if (m.image_tissue(sys, k, pt) != Tissue::AortaBlood &&
            m.image_tissue(sys, k, pt) != Tissue::LvBlood)
          continue;
        sa += a.at(i, j, k);
        sb += b.at(i, j, k);
        ++n;
      }
  REQUIRE(n > 5);
  CHECK(sa < 0.7 * sb);
  CHECK(m.shape(12).flow_void == 0);  // diastole: none
  // Partial volume off: each slice samples its mid plane; the slab volume becomes area x T.
  PhantomOptions thin = o;
  thin.partial_volume = false;
  thin.hrv = 0;
  const HeartModel mt(thin);
  double v = 0;
  for (int k = 0; k < thin.slices; ++k)
    v += HeartModel::cavity_area_mm2(mt.shape(0), mt.slice_z(k)) * thin.spacing.z / 1000;
  CHECK(mt.lv_volume_in_slabs_ml(0) == Approx(v));
}

TEST_CASE("patient truth.json: round trip, masks, io.Phantom, io.CineMri and the CLI",
          "[phantom][realism][nodes]") {
  PhantomOptions o = patient(3);
  o.matrix = 128;
  o.spacing = {2.5, 2.5, 10};
  o.slices = 10;
  const HeartModel m(o);
  const auto t = m.truth();
  const HeartModel back = HeartModel::from_truth(t);
  CHECK(back.options().to_json() == o.to_json());
  CHECK(back.lv_volume_ml(1) == m.lv_volume_ml(1));
  CHECK(back.slice_shift_mm(4) == m.slice_shift_mm(4));
  CHECK(t["realism"]["params"]["slice_shift_mm"] == 4.0);
  CHECK(t["realism"]["slices"].size() == 10);
  CHECK(t["phases"][0].contains("positions_patient_mm"));

  const fs::path out = test::temp_dir("phantom_realism_node");
  for (const char* type : {"io.Phantom", "io.CineMri"}) {
    INFO(type);
    Graph g;
    json params{{"realism", "patient"}, {"phases", 3}, {"seed", 1}, {"hrv", 0.02}};
    if (std::string(type) == "io.Phantom")
      params.merge_patch(json{{"matrix", 128}, {"slices", 10}, {"spacing", {2.5, 2.5, 10}}});
    g.add_node("ph", type, params);
    g.add_node("sink", "core.Sink", json{{"keep_payloads", 100}, {"write", false}});
    g.add_link("ph.volume", "sink.in");
    RunOptions ro;
    ro.out_dir = out / type;
    Executor ex(g, ro);
    REQUIRE(ex.run().status == RunStatus::Ok);
    const json tj = json::parse(test::read_text(out / type / "truth.json"));
    PhantomOptions want = o;
    want.hrv = 0.02;
    if (std::string(type) == "io.CineMri") {
      want.matrix = 256;
      want.slices = 12;
      want.spacing = {1.5, 1.5, 8};
    }
    CHECK(tj["options"] == json(want.to_json()));
    const HeartModel wm(want);
    const VolumeGeometry wg = wm.geometry();
    REQUIRE(tj["lv_cavity_masks"]["image"].size() == 3);
    const CavityMasks cm = lv_cavity_masks(wm, 2);
    CHECK(mask_from_rle(tj["lv_cavity_masks"]["image"][2], wg) == cm.image);
    CHECK(mask_from_rle(tj["lv_cavity_masks"]["corrected"][2], wg) == cm.corrected);
    CHECK(cm.image != cm.corrected);
    const auto* sink = dynamic_cast<SinkNode*>(ex.node("sink"));
    REQUIRE(sink->records().size() == 3);
  }

  const fs::path dir = test::temp_dir("phantom_realism_cli");
  auto r =
      test::cathflow_cli("phantom --out " + test::shell_quote(dir.string()) +
                         " --realism patient --phases 2 --matrix 96 --spacing 3,3,10"
                         " --slices 10 --slice-shift 2 --flow-voids 0 --papillary off --quiet");
  REQUIRE(r.exit_code == 0);
  const json tj = json::parse(test::read_text(dir / "truth.json"));
  CHECK(tj["options"]["slice_shift_mm"] == 2.0);
  CHECK(tj["options"]["flow_voids"] == 0.0);
  CHECK(tj["options"]["papillary"] == false);
  CHECK(tj["options"]["outflow_tract"] == true);
  CHECK(tj["lv_cavity_masks"]["image"].size() == 2);
  r = test::cathflow_cli("phantom --out " + test::shell_quote(dir.string()) + " --realism cartoon");
  CHECK(r.exit_code == 2);
  r = test::cathflow_cli("phantom --out " + test::shell_quote(dir.string()) + " --hrv 0.5");
  CHECK(r.exit_code == 2);
  CHECK(r.output.find("hrv") != std::string::npos);
}

namespace {

// A figure panel: a crop of slice k of `v` around the LV centre, or a long-axis reformat.
struct Panel {
  int w = 0, h = 0;
  std::vector<float> px;
};

Panel crop(const HeartModel& m, const Volume& v, int k, int half = 48) {
  const Mat4 inv = inverse(v.geom.index_to_patient);
  const Vec3 c = inv.transform_point(m.to_patient({4, 0, m.slice_z(k)}));
  Panel p;
  p.w = p.h = 2 * half;
  for (int j = 0; j < p.h; ++j)
    for (int i = 0; i < p.w; ++i) {
      const int a = std::clamp(static_cast<int>(c.x) - half + i, 0, v.geom.size[0] - 1);
      const int b = std::clamp(static_cast<int>(c.y) - half + j, 0, v.geom.size[1] - 1);
      p.px.push_back(v.at(a, b, k));
    }
  return p;
}

// Vertical reformat through the LV axis: rows = slices (apex at the bottom), each slice as tall
// as its thickness.
Panel reformat(const HeartModel& m, const Volume& v, int half = 48) {
  const Mat4 inv = inverse(v.geom.index_to_patient);
  const Vec3 c = inv.transform_point(m.to_patient({4, 0, m.slice_z(0)}));
  const int rep = std::max(1, static_cast<int>(std::lround(v.geom.spacing[2] / v.geom.spacing[1])));
  Panel p;
  p.w = 2 * half;
  p.h = v.geom.size[2] * rep;
  for (int r = 0; r < p.h; ++r) {
    const int k = v.geom.size[2] - 1 - r / rep;
    for (int i = 0; i < p.w; ++i) {
      const int a = std::clamp(static_cast<int>(c.x) - half + i, 0, v.geom.size[0] - 1);
      p.px.push_back(v.at(a, std::clamp(static_cast<int>(c.y), 0, v.geom.size[1] - 1), k));
    }
  }
  return p;
}

// Panels side by side, 2x enlarged, one grey window for all (0 .. 90th percentile x 1.15).
void write_figure(const fs::path& file, const std::vector<Panel>& ps) {
  std::vector<float> all;
  for (const auto& p : ps) all.insert(all.end(), p.px.begin(), p.px.end());
  std::nth_element(all.begin(), all.begin() + static_cast<long>(0.97 * (all.size() - 1)),
                   all.end());
  const float top = std::max(1.0f, all[static_cast<std::size_t>(0.97 * (all.size() - 1))] * 1.05f);
  int w = 0, h = 0;
  for (const auto& p : ps) w += 2 * p.w + 6, h = std::max(h, 2 * p.h);
  w -= 6;
  std::vector<std::uint8_t> img(static_cast<std::size_t>(w) * h, 255);
  int x0 = 0;
  for (const auto& p : ps) {
    for (int y = 0; y < 2 * p.h; ++y)
      for (int x = 0; x < 2 * p.w; ++x)
        img[static_cast<std::size_t>(y) * w + x0 + x] = static_cast<std::uint8_t>(std::clamp(
            255.0f * p.px[static_cast<std::size_t>(y / 2) * p.w + x / 2] / top, 0.0f, 255.0f));
    x0 += 2 * p.w + 6;
  }
  io::write_gray_png(file, w, h, img);
}

PhantomOptions fig_patient() {
  PhantomOptions o = PhantomOptions::preset("patient");
  o.contrast = "unenhanced";
  o.phases = 20;
  return o;
}

}  // namespace

// Writes docs/figures/phantom_*.png (run on demand: nodes_io_tests "[.figures]"). Each figure
// shows one feature: without it (left) and with it (right), the rest of the patient preset on.
TEST_CASE("phantom figures for the user guide", "[.figures]") {
  const fs::path dir = test::source_dir() / "docs" / "figures";
  const PhantomOptions base = fig_patient();
  const HeartModel pm(base);
  auto without = [&](auto edit) {
    PhantomOptions o = base;
    edit(o);
    return HeartModel(o);
  };
  const int mid = 5, basal = 9, apical = 2, ed = 0, es = 7, sys = 3;
  {
    PhantomOptions s;  // the simple phantom, same contrast
    s.contrast = "unenhanced";
    const HeartModel sm(s);
    write_figure(dir / "phantom_simple_vs_patient.png",
                 {crop(sm, render_phase(sm, ed), 6), crop(pm, render_phase(pm, ed), mid)});
  }
  auto pair = [&](const char* name, const HeartModel& off, int phase, int k) {
    write_figure(dir / name,
                 {crop(off, render_phase(off, phase), k), crop(pm, render_phase(pm, phase), k)});
  };
  pair("phantom_outflow_tract.png", without([](auto& o) { o.outflow_tract = false; }), ed, 10);
  pair("phantom_left_atrium.png", without([](auto& o) { o.left_atrium = false; }), es, basal);
  pair("phantom_rv_wrap.png", without([](auto& o) { o.rv_wrap = false; }), ed, basal);
  pair("phantom_papillary.png", without([](auto& o) { o.papillary = false; }), ed, mid - 1);
  {
    const HeartModel off = without([](auto& o) { o.extra_structure = false; });
    write_figure(dir / "phantom_extra_structure.png", {crop(off, render_phase(off, ed), apical, 80),
                                                       crop(pm, render_phase(pm, ed), apical, 80)});
  }
  pair("phantom_flow_voids.png", without([](auto& o) { o.flow_voids = 0; }), sys, 10);
  pair("phantom_partial_volume.png", without([](auto& o) { o.partial_volume = false; }), es, basal);
  write_figure(dir / "phantom_thickening.png",
               {crop(pm, render_phase(pm, ed), mid), crop(pm, render_phase(pm, es), mid)});
  {
    const HeartModel off = without([](auto& o) {
      o.coil_shading = 0;
      o.thorax = false;
    });
    const HeartModel thx = without([](auto& o) { o.coil_shading = 0; });
    Panel field = crop(pm, render_phase(pm, ed), mid, 110);
    {  // the coil field itself, 0.7 .. 1.3 mapped onto the image's grey range
      const Mat4 inv = inverse(pm.geometry().index_to_patient);
      const Vec3 c = inv.transform_point(pm.to_patient({4, 0, pm.slice_z(mid)}));
      const float top = *std::max_element(field.px.begin(), field.px.end());
      for (int j = 0; j < field.h; ++j)
        for (int i = 0; i < field.w; ++i) {
          const Vec3 p = pm.geometry().to_patient(
              {std::floor(c.x) - 110 + i, std::floor(c.y) - 110 + j, double(mid)});
          field.px[static_cast<std::size_t>(j) * field.w + i] =
              static_cast<float>(0.8 * top * (pm.coil_field(p) - 0.7) / 0.6);
        }
    }
    write_figure(
        dir / "phantom_coil_thorax.png",
        {crop(off, render_phase(off, ed), mid, 110), crop(thx, render_phase(thx, ed), mid, 110),
         crop(pm, render_phase(pm, ed), mid, 110), field});
  }
  {
    const HeartModel hi = without([](auto& o) { o.snr = 60; });
    const HeartModel lo = without([](auto& o) { o.snr = 8; });
    write_figure(dir / "phantom_noise.png",
                 {crop(hi, render_phase(hi, ed), mid), crop(pm, render_phase(pm, ed), mid),
                  crop(lo, render_phase(lo, ed), mid)});
  }
  {
    const HeartModel off = without([](auto& o) { o.slice_shift_mm = 0; });
    write_figure(dir / "phantom_slice_shifts.png",
                 {reformat(off, render_phase(off, ed)), reformat(pm, render_phase(pm, ed))});
    // Heart-rate variability: each row a slice, a tick at each phase's trigger time (0 .. the
    // longest RR). Without it the ticks line up in columns; with it each breath-hold's own RR
    // spreads them.
    auto chart = [&](const HeartModel& h) {
      Panel p;
      p.w = 200;
      p.h = 8 * h.options().slices;
      p.px.assign(static_cast<std::size_t>(p.w) * p.h, 0.0f);
      double rr = 0;
      for (int k = 0; k < h.options().slices; ++k) rr = std::max(rr, h.slice_rr_ms(k));
      for (int k = 0; k < h.options().slices; ++k)
        for (int ph = 0; ph < h.phase_count(); ++ph) {
          const int x = static_cast<int>(h.slice_trigger_time_ms(ph, k) / rr * (p.w - 1));
          for (int y = 8 * k + 1; y < 8 * k + 7; ++y)
            p.px[static_cast<std::size_t>(y) * p.w + x] = 1;
        }
      return p;
    };
    const HeartModel nohrv = without([](auto& o) { o.hrv = 0; });
    write_figure(dir / "phantom_hrv.png", {chart(nohrv), chart(pm)});
  }
  CHECK(fs::exists(dir / "phantom_slice_shifts.png"));
}
