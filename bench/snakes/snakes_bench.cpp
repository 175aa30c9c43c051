// bench/snakes/snakes_bench.cpp — figures of the B-spline snakes beside scikit-image's
// active_contour (Debian /usr/bin/python3, python3-skimage) from the same starts:
//   1. unenhanced phantom: the full propagation from a half-radius circle on the middle slice at
//      phase 0 (ours), and every scored slice/phase from its own half-radius circle (ours and
//      the peer, single-slice snakes);
//   2. RVSC p09: 0020 from the expert contour shrunk by 20 %; 0022 (ED) the same, then 0023 (ES)
//      from the ED result shrunk by init_shrink;
//   3. speed: ms per snake per slice, and 12 slices x 20 phases x 2 snakes (LV endo + epi).
// Usage: bench_snakes [--detail] [--quick] [--speed] [--set=param=value ...]; reads ../shared/data
// when present. --detail prints every slice-phase of the propagation (status, Dice, contour
// distance, the truth's level);
// --quick stops after the phantom propagation's scores; --speed times the LV endo + epi
// propagation with and without the partial-volume step (twice each) after the propagation.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/phantom/phantom_image.hpp"
#include "nodes/segmentation/snake_propagation.hpp"
#include "snake_phantom.hpp"
#include "snake_rvsc.hpp"
#include "snake_synthetic.hpp"

using namespace cathflow;
using namespace cathflow::snake;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {
double secs(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Job {
  std::string id;
  ImageF image;
  std::vector<Point2> start;
  std::string from;
  double shrink = 1;
};

void write_raw(const fs::path& p, const ImageF& im) {
  std::ofstream o(p, std::ios::binary);
  o.write(reinterpret_cast<const char*>(im.pixels.data()),
          static_cast<std::streamsize>(im.pixels.size() * sizeof(float)));
}

std::vector<Point2> polygon_of(const nlohmann::json& j) {
  std::vector<Point2> p;
  for (const auto& q : j) p.push_back({q[0].get<double>(), q[1].get<double>()});
  return p;
}
}  // namespace

int main(int argc, char** argv) {
  bool detail = false, quick = false, speed = false;
  SnakeParams sp;
  PropagationParams pp;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--detail")
      detail = true;
    else if (arg == "--quick")
      quick = true;
    else if (arg == "--speed")
      speed = true;
    else if (arg.rfind("--set=", 0) == 0) {
      // --set=name=value: a snake or propagation param of the phantom runs (for settings search)
      const std::string kv = arg.substr(6);
      const auto eq = kv.find('=');
      const std::string k = kv.substr(0, eq);
      const double v = eq == std::string::npos ? 0 : std::atof(kv.c_str() + eq + 1);
      if (k == "control_points")
        sp.control_points = int(v);
      else if (k == "region_weight")
        sp.region_weight = v;
      else if (k == "flux_weight")
        sp.flux_weight = v;
      else if (k == "regularity_weight")
        sp.regularity_weight = v;
      else if (k == "band_width_mm")
        sp.band_width_mm = v;
      else if (k == "smoothing_mm")
        sp.smoothing_mm = v;
      else if (k == "levels")
        sp.levels = int(v);
      else if (k == "end_area_fraction")
        pp.end_area_fraction = v;
      else if (k == "end_contrast_fraction")
        pp.end_contrast_fraction = v;
      else if (k == "end_phase_contrast_fraction")
        pp.end_phase_contrast_fraction = v;
      else if (k == "init_shrink")
        pp.init_shrink = v;
      else if (k == "partial_volume")
        pp.partial_volume = v != 0;
      else {
        std::fprintf(stderr, "bench_snakes: unknown param '%s'\n", k.c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr,
                   "bench_snakes: unknown argument '%s' (expected --detail, --quick, --speed, "
                   "--set=name=value)\n",
                   arg.c_str());
      return 2;
    }
  }
  const fs::path tmp =
      fs::temp_directory_path() / ("cathflow_bench_snakes_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  std::vector<Job> jobs;
  std::printf(
      "bench/snakes (the machine is shared with other engineers compiling: times are upper "
      "bounds)\n");

  // ---- 1. phantom
  phantom::PhantomOptions po;
  po.contrast = "unenhanced";
  const phantom::HeartModel model(po);
  auto t0 = Clock::now();
  std::vector<std::shared_ptr<const Volume>> vols;
  for (int p = 0; p < model.phase_count(); ++p)
    vols.push_back(std::make_shared<Volume>(phantom::render_phase(model, p)));
  std::printf("phantom rendered in %.1f s (%d phases, %d slices, %dx%d)\n", secs(t0),
              model.phase_count(), po.slices, po.matrix, po.matrix);
  const VolumeGeometry g = model.geometry();
  const int nz = g.size[2], k0 = nz / 2;
  const auto truth0 = test::lv_truth_polygon(model, 0, k0);
  auto stack_with = [&](const std::vector<std::pair<std::string, std::vector<Point2>>>& cs) {
    auto init = std::make_shared<ContourStack>();
    ContourSlice sl = empty_contour_slice(g, k0);
    for (const auto& [label, poly] : cs) {
      Contour c;
      c.label = label;
      for (const auto& q : poly) c.samples.push_back(pixel_to_patient(g, k0, q));
      sl.contours.push_back(c);
    }
    init->slices.push_back(sl);
    return init;
  };
  t0 = Clock::now();
  const auto prop = propagate_snakes(
      vols, {stack_with({{"lv_endo", test::half_radius_circle(*truth0)}})}, sp, pp);
  const double t_prop = secs(t0);
  // Scored slices: every slice-phase the blood pool is on, as in snake_phantom_test.
  struct Score {
    double worst = 1, sum = 0, worst_mcd = 0, sum_mcd = 0;
    int n = 0, missed = 0;
  };
  auto score = [](Score& s, double d, double m) {
    s.worst = std::min(s.worst, d);
    s.sum += d;
    s.worst_mcd = std::max(s.worst_mcd, m);
    s.sum_mcd += m;
    ++s.n;
  };
  Score ours_prop, ours_single, peer_single;
  std::vector<std::tuple<int, int, test::SlabTruth>> scored;  // phase, slice, truth
  int spurious = 0, knife = 0, tips = 0;
  for (int p = 0; p < model.phase_count(); ++p) {
    for (int k = 0; k < nz; ++k) {
      // Every slice-phase the blood pool is on, with the slab's partial-volume truth, as
      // snake_phantom_test defines it (test::classify_slab).
      const test::SlabClass sc = test::classify_slab(model, p, k);
      const auto& truth = sc.truth;
      const Contour* found = nullptr;
      for (const auto& sl : prop.stacks[p].slices)
        if (sl.slice_index == k)
          for (const auto& c : sl.contours)
            if (!c.flagged) found = &c;
      std::string status = "-", note;
      for (const auto& e : prop.diagnostics["entries"])
        if (e["phase"] == p && e["slice"] == k) {
          status = e["status"].get<std::string>();
          note = e["note"].get<std::string>();
        }
      if (sc.knife_edge && (!truth || !found)) {  // either answer accepted
        ++knife;
        if (detail)
          std::printf("  phase %2d slice %2d: base knife edge (axis fill %.3f); snake %s %s\n", p,
                      k, sc.axis_fill, status.c_str(), note.c_str());
        continue;
      }
      if (sc.apex_tip) {  // no 2-D contour defined (see classify_slab): scored by volume
        ++tips;
        if (detail)
          std::printf(
              "  phase %2d slice %2d: apex tip inside the slab (axis fill %.3f, half-depth "
              "region %.0f px); snake %s %s\n",
              p, k, sc.axis_fill, std::abs(signed_area(truth->polygon)), status.c_str(),
              note.c_str());
        continue;
      }
      if (!sc.on) {
        spurious += found != nullptr;
        if (detail && status != "-")
          std::printf("  phase %2d slice %2d: not on (axis fill %.3f); snake %s %s\n", p, k,
                      sc.axis_fill, status.c_str(), note.c_str());
        continue;
      }
      scored.emplace_back(p, k, *truth);
      if (!found) {
        ++ours_prop.missed;
        if (detail)
          std::printf(
              "  phase %2d slice %2d: on (level %.3f, centre %.3f, axis fill %.3f, area %.0f px), "
              "MISSED: %s %s\n",
              p, k, truth->rho, truth->centre_rho, truth->axis_fill,
              std::abs(signed_area(truth->polygon)), status.c_str(), note.c_str());
        continue;
      }
      std::vector<Point2> px;
      for (const auto& q : found->samples) px.push_back(patient_to_pixel(g, k, q, "sample"));
      const double d = test::dice(px, truth->inside, g.size[0], g.size[1], truth->box);
      const double m = test::mean_contour_distance(px, truth->polygon);
      score(ours_prop, d, m);
      if (detail)
        std::printf(
            "  phase %2d slice %2d: on (level %.3f, centre %.3f, area %.0f px) Dice %.4f MCD "
            "%.3f px%s\n",
            p, k, truth->rho, truth->centre_rho, std::abs(signed_area(truth->polygon)), d, m,
            d < 0.95 || m > 1 ? "  <-- below goal" : "");
    }
  }
  // Speed: LV endo + epi over 12 slices x 20 phases.
  const auto& s0 = model.shape(0);
  (void)s0;
  std::vector<Point2> epi_start;
  {
    // The epicardium: the truth endocardium grown outward by 70 % of the wall (a start near it).
    const Point2 c = centroid(*truth0);
    const double r_endo = std::sqrt(std::abs(signed_area(*truth0)) / M_PI);
    const double wall_px =
        (model.shape(0).lv_outer.semi_axes.x - model.shape(0).lv_blood.semi_axes.x) / g.spacing[0];
    epi_start = scale_about_centroid(*truth0, (r_endo + 0.7 * wall_px) / r_endo);
    (void)c;
  }
  if (speed) {
    // The partial-volume step's cost: LV endo + epi with and without it, same run, same load.
    for (int rep = 0; rep < 2; ++rep)
      for (bool pv : {false, true}) {
        PropagationParams q = pp;
        q.partial_volume = pv;
        t0 = Clock::now();
        const auto r2 = propagate_snakes(
            vols,
            {stack_with({{"lv_endo", test::half_radius_circle(*truth0)}, {"lv_epi", epi_start}})},
            sp, q);
        std::printf("LV endo + epi propagation, partial_volume %s: %.2f s (%zu entries)\n",
                    pv ? "on " : "off", secs(t0), r2.diagnostics["entries"].size());
      }
    fs::remove_all(tmp);
    return 0;
  }
  if (quick) {
    std::printf(
        "propagation %.2f s: %zu on, missed %d, spurious %d, apex tip %d, knife edge %d; Dice "
        "worst %.4f mean %.4f; MCD worst %.3f px\n",
        t_prop, scored.size(), ours_prop.missed, spurious, tips, knife, ours_prop.worst,
        ours_prop.n ? ours_prop.sum / ours_prop.n : 0, ours_prop.worst_mcd);
    fs::remove_all(tmp);
    return 0;
  }
  // Single-slice snakes from each scored slice's own half-radius circle (ours now, peer later).
  double t_single = 0;
  int n_single = 0;
  for (const auto& [p, k, truth] : scored) {
    const auto start = test::half_radius_circle(truth.polygon, 64);
    SliceSnake s;
    s.label = "lv_endo";
    s.polarity = Polarity::Bright;
    s.control_points = ClosedBSpline::fit(start, sp.control_points).control_points();
    t0 = Clock::now();
    const auto r = run_slice(*vols[p], k, {s}, sp);
    t_single += secs(t0);
    ++n_single;
    score(ours_single, test::dice(r[0].samples, truth.inside, g.size[0], g.size[1], truth.box),
          test::mean_contour_distance(r[0].samples, truth.polygon));
    if ((p % 4) == 0) {  // the peer is slow: every 4th phase
      Job j;
      j.id = "ph_" + std::to_string(p) + "_" + std::to_string(k);
      j.image = slice_image(*vols[p], k);
      j.start = start;
      jobs.push_back(std::move(j));
    }
  }
  t0 = Clock::now();
  const auto prop2 = propagate_snakes(
      vols, {stack_with({{"lv_endo", test::half_radius_circle(*truth0)}, {"lv_epi", epi_start}})},
      sp, pp);
  const double t_prop2 = secs(t0);
  int snakes2 = 0;
  for (const auto& e : prop2.diagnostics["entries"]) (void)e, ++snakes2;

  // ---- 2. RVSC
  const char* env = std::getenv("CATHFLOW_SHARED_DATA");
  const fs::path data =
      env ? fs::path(env) : fs::path(CATHFLOW_SOURCE_DIR) / ".." / "shared" / "data";
  const fs::path rv = data / "dicom" / "rvsc-p09";
  const bool have_rv = fs::exists(rv / "P09dicom" / "P09-0020.dcm");
  struct Rv {
    std::string name;
    double start = 0, ours = 0;
    double peer = -1;
  };
  std::vector<Rv> rvs;
  std::map<std::string, std::vector<Point2>> experts;
  std::map<std::string, test::RvscImage> rvim;
  double t_rv = 0;
  int n_rv = 0;
  if (have_rv) {
    for (const char* id : {"0020", "0022", "0023"}) {
      rvim[id] = test::read_rvsc_dicom(rv / "P09dicom" / (std::string("P09-") + id + ".dcm"));
      experts[id] = test::read_rvsc_contour(rv / "P09contours-manual" /
                                            (std::string("P09-") + id + "-icontour-manual.txt"));
    }
    auto dice_rv = [&](const std::string& id, const std::vector<Point2>& p) {
      const auto& ex = experts[id];
      return test::dice_polygons(p, ex, rvim[id].image.width, rvim[id].image.height);
    };
    for (const char* id : {"0020", "0022"}) {
      const auto start = scale_about_centroid(experts[id], 0.8);
      t0 = Clock::now();
      const auto r = test::rvsc_snake(rvim[id], start, 20, sp);
      t_rv += secs(t0), ++n_rv;
      rvs.push_back({id, dice_rv(id, start), dice_rv(id, r.samples)});
      Job j;
      j.id = std::string("rv_") + id;
      j.image = rvim[id].image;
      j.start = start;
      jobs.push_back(j);
      if (std::string(id) == "0022") {
        const double sh = pp.init_shrink;
        const auto start3 = scale_about_centroid(r.samples, sh);
        t0 = Clock::now();
        const auto r3 = test::rvsc_snake(rvim["0023"], start3, 20, sp);
        t_rv += secs(t0), ++n_rv;
        rvs.push_back({"0022->0023", dice_rv("0023", r.samples), dice_rv("0023", r3.samples)});
        Job j3;
        j3.id = "rv_0023";
        j3.image = rvim["0023"].image;
        j3.from = "rv_0022";
        j3.shrink = sh;
        jobs.push_back(j3);
      }
    }
  }

  // ---- peer
  nlohmann::json jj = nlohmann::json::array();
  for (const auto& j : jobs) {
    const fs::path f = tmp / (j.id + ".f32");
    write_raw(f, j.image);
    nlohmann::json o{
        {"id", j.id}, {"image", f.string()}, {"width", j.image.width}, {"height", j.image.height}};
    if (!j.from.empty())
      o["from"] = j.from, o["shrink"] = j.shrink;
    else {
      nlohmann::json pts = nlohmann::json::array();
      for (const auto& q : j.start) pts.push_back({q.x, q.y});
      o["start"] = pts;
    }
    jj.push_back(o);
  }
  std::ofstream(tmp / "jobs.json") << jj.dump();
  const std::string script = std::string(CATHFLOW_SOURCE_DIR) + "/bench/snakes/skimage_peer.py";
  const std::string cmd = "/usr/bin/python3 " + script + " " + (tmp / "jobs.json").string() + " " +
                          (tmp / "peer.json").string();
  t0 = Clock::now();
  const int rc = std::system(cmd.c_str());
  nlohmann::json peer;
  double t_peer = 0;
  int n_peer = 0;
  if (rc == 0) {
    peer = nlohmann::json::parse(std::ifstream(tmp / "peer.json"));
    for (const auto& [p, k, truth] : scored) {
      const std::string id = "ph_" + std::to_string(p) + "_" + std::to_string(k);
      if (!peer.contains(id)) continue;
      const auto c = polygon_of(peer[id]["contour"]);
      score(peer_single, test::dice(c, truth.inside, g.size[0], g.size[1], truth.box),
            test::mean_contour_distance(c, truth.polygon));
      t_peer += peer[id]["seconds"].get<double>(), ++n_peer;
    }
    for (auto& r : rvs) {
      const std::string id = r.name == "0022->0023" ? "rv_0023" : "rv_" + r.name;
      const std::string img = r.name == "0022->0023" ? "0023" : r.name;
      if (!peer.contains(id)) continue;
      const auto c = polygon_of(peer[id]["contour"]);
      r.peer = test::dice_polygons(c, experts[img], rvim[img].image.width, rvim[img].image.height);
      t_peer += peer[id]["seconds"].get<double>(), ++n_peer;
    }
  } else {
    std::printf("peer failed (exit %d): %s\n", rc, cmd.c_str());
  }
  fs::remove_all(tmp);

  // ---- report
  std::printf(
      "\n== unenhanced phantom, LV endocardium, %zu slice-phases the blood pool is on (truth: "
      "the pixels where it fills at least half of the 8 mm slab's depth); %d spurious contours "
      "where it is not.\nNot scored by Dice: %d apex-tip slabs (the pool's apex lies inside the "
      "slab: a dome of blood whose depth falls smoothly to 0 at its rim, so the image's edge is "
      "the rim and the half-depth line is no edge: no 2-D contour is defined; the blood there is "
      "counted by the partial-volume estimate, see tests/nodes/segmentation); %d base "
      "knife-edge slabs without a contour on one side (axis fill 0.5 +- 0.05: the half-depth "
      "rule flips between the whole section and nothing while the image shows the same region at "
      "about half contrast; shape is scored where both have one)\n",
      scored.size(), spurious, tips, knife);
  std::printf("%-44s %8s %8s %10s %10s %6s\n", "", "Dice min", "mean", "MCD max px", "mean px",
              "n");
  std::printf("%-44s %8.4f %8.4f %10.3f %10.3f %6d (missed %d)\n",
              "ours: propagation from 1 start (goal >=0.95, <=1 px)", ours_prop.worst,
              ours_prop.n ? ours_prop.sum / ours_prop.n : 0, ours_prop.worst_mcd,
              ours_prop.n ? ours_prop.sum_mcd / ours_prop.n : 0, ours_prop.n, ours_prop.missed);
  std::printf("%-44s %8.4f %8.4f %10.3f %10.3f %6d\n",
              "ours: each slice from its half-radius circle", ours_single.worst,
              ours_single.sum / std::max(1, ours_single.n), ours_single.worst_mcd,
              ours_single.sum_mcd / std::max(1, ours_single.n), ours_single.n);
  if (peer_single.n)
    std::printf("%-44s %8.4f %8.4f %10.3f %10.3f %6d (every 4th phase)\n",
                "skimage active_contour, same starts", peer_single.worst,
                peer_single.sum / peer_single.n, peer_single.worst_mcd,
                peer_single.sum_mcd / peer_single.n, peer_single.n);
  if (have_rv) {
    std::printf("\n== RVSC p09 RV endocardium, Dice vs expert\n%-14s %8s %8s %10s\n", "", "start",
                "ours", "skimage");
    for (const auto& r : rvs)
      std::printf("%-14s %8.3f %8.3f %10.3f\n", r.name.c_str(), r.start, r.ours, r.peer);
    std::printf("(goals: 0020 >= 0.85, 0022->0023 >= 0.80)\n");
  } else {
    std::printf("\n(RVSC data absent at %s: skipped)\n", rv.string().c_str());
  }
  const double ms_ours = 1000 * (t_single + t_rv) / std::max(1, n_single + n_rv);
  const double ms_peer = n_peer ? 1000 * t_peer / n_peer : 0;
  std::printf("\n== speed\n");
  std::printf(
      "ours: %.2f ms per snake per slice (single slices, incl. image preparation; goal <= 20 ms)\n",
      ms_ours);
  if (n_peer)
    std::printf("skimage active_contour: %.1f ms per snake per slice (ratio peer/ours %.1fx)\n",
                ms_peer, ms_peer / ms_ours);
  std::printf(
      "ours: propagation, 1 snake: %.2f s; LV endo + epi (%d slice-phase-snakes): %.2f s (goal 12 "
      "x 20 x 2 <= 10 s), flagged %d\n",
      t_prop, snakes2, t_prop2, prop2.flagged);
  return 0;
}
