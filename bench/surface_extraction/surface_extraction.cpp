// bench/surface_extraction/surface_extraction.cpp — the issue-4 table: adaptive Delaunay
// surface extraction (CGAL Mesh_3) against marching cubes, marching cubes + Garland–Heckbert
// decimation, and VTK's flying edges + windowed-sinc smoothing + quadric decimation, on the
// phantom's LV blood pool (errors against its exact analytic surface), plus speed: Delaunay per
// phase on one core, the 20-phase graph at 2 vs 1 threads, marching-cubes throughput next to
// vtkFlyingEdges3D / vtkMarchingCubes on the same volume. One run, one table.
// Usage: bench_surface_extraction [--no-vtk] [--no-graph] [--sweep]
// --sweep: instead of the table, the settings search behind the saved graph and the table's rows:
// Delaunay over a grid of threshold level x sigma x facet size x facet distance on both cases
// (phase 0), against marching cubes on the same grey field.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/graph/executor.hpp"
#include "core/graph/graph_io.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/marching_cubes.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "nodes/segmentation/binary_ops.hpp"

using namespace cathflow;
namespace fs = std::filesystem;

namespace {

// The 1-minute load average (/proc/loadavg), printed beside the figures: the machine is shared.
double load_average() {
  std::ifstream f("/proc/loadavg");
  double l = -1;
  f >> l;
  return l;
}

double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}
double wall_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Row {
  std::string case_name, method;
  std::size_t triangles = 0;
  double mean = 0, max = 0, min_angle = 0, vol_err = 0;
  std::size_t components = 0;
  double ms = 0;
};
std::vector<Row> rows;

void add_row(const std::string& c, const std::string& m, const Mesh& mesh,
             const phantom::HeartModel& model, int phase, double ms) {
  Row r;
  r.case_name = c;
  r.method = m;
  r.triangles = mesh.triangles.size();
  const auto d = meshing::distance_to_function(
      meshing::sample_surface(mesh, 1.0),
      [&](const Vec3& p) { return model.lv_blood_surface_distance(phase, p); });
  r.mean = d.mean;
  r.max = d.max;
  r.min_angle = meshing::angle_stats(mesh).min_deg;
  r.vol_err = 100 * (enclosed_volume_mm3(mesh) / 1000 / model.lv_volume_ml(phase) - 1);
  r.components = meshing::analyse_topology(mesh).components;
  r.ms = ms;
  rows.push_back(r);
}

LabelVolume lv_mask(const phantom::HeartModel& model, int phase, const Volume& v,
                    double level = 560.0) {
  // The saved graphs' fixed level: about midway between blood (1000) and tissue (140-230).
  const LabelVolume t = segmentation::threshold_above(v, level);
  const auto cc = segmentation::connected_components(t, segmentation::Connectivity::Six);
  std::array<int, 3> ijk{};
  if (!segmentation::patient_to_voxel(t.geom, model.to_patient(model.shape(phase).lv_blood.centre),
                                      ijk))
    throw std::runtime_error("LV centre outside the volume");
  return segmentation::keep_component(t, cc, cc.id[t.geom.index(ijk[0], ijk[1], ijk[2])], 1);
}

// The VTK peer on a field: throughput and the smoothing+decimation pipeline at `budget`.
struct VtkResult {
  bool ok = false;
  double fe_s = 0, mc_s = 0;
  Mesh pipeline;
};
VtkResult run_vtk(const meshing::SurfaceField& f, std::size_t budget, const fs::path& dir) {
  VtkResult r;
  const fs::path raw = dir / "field.raw", out = dir / "vtk_mesh.bin", js = dir / "vtk.json";
  {
    std::ofstream o(raw, std::ios::binary);
    o.write(reinterpret_cast<const char*>(f.values.data()), f.values.size() * sizeof(float));
  }
  const std::string cmd = "/usr/bin/python3 " + std::string(CATHFLOW_BENCH_DIR) + "/vtk_peer.py " +
                          raw.string() + " " + std::to_string(f.geom.size[0]) + " " +
                          std::to_string(f.geom.size[1]) + " " + std::to_string(f.geom.size[2]) +
                          " " + std::to_string(f.iso) + " " + std::to_string(budget) + " " +
                          out.string() + " > " + js.string();
  if (std::system(cmd.c_str()) != 0) return r;
  const json j = json::parse(std::ifstream(js));
  r.fe_s = j["flying_edges_s"];
  r.mc_s = j["marching_cubes_s"];
  std::ifstream in(out, std::ios::binary);
  std::int64_t n[2];
  in.read(reinterpret_cast<char*>(n), sizeof n);
  std::vector<double> p(n[0] * 3);
  std::vector<std::int32_t> t(n[1] * 3);
  in.read(reinterpret_cast<char*>(p.data()), p.size() * sizeof(double));
  in.read(reinterpret_cast<char*>(t.data()), t.size() * sizeof(std::int32_t));
  for (std::int64_t v = 0; v < n[0]; ++v)
    r.pipeline.vertices.push_back(f.geom.to_patient({p[3 * v], p[3 * v + 1], p[3 * v + 2]}));
  for (std::int64_t q = 0; q < n[1]; ++q)
    r.pipeline.triangles.push_back(
        {std::uint32_t(t[3 * q]), std::uint32_t(t[3 * q + 1]), std::uint32_t(t[3 * q + 2])});
  // VTK's vtkImageData is right-handed in index space; our map may mirror.
  if (meshing::linear_determinant(f.geom.index_to_patient) < 0)
    for (auto& tr : r.pipeline.triangles) std::swap(tr[1], tr[2]);
  r.ok = true;
  return r;
}

struct Throughput {
  double ours_vps = 0, fe_vps = 0, vtkmc_vps = 0;
  std::size_t voxels = 0;
};

// The settings search: Delaunay rows over sigma x size x distance for one case at phase 0.
void sweep(const std::string& name, const phantom::PhantomOptions& o, std::vector<double> levels,
           std::vector<double> sigmas, std::vector<double> sizes, std::vector<double> dists) {
  const phantom::HeartModel model(o);
  const Volume v = phantom::render_phase(model, 0);
  for (double level : levels) {
    const LabelVolume mask = lv_mask(model, 0, v, level);
    const meshing::SurfaceField grey = meshing::make_surface_field(mask, {}, &v, level);
    const Mesh mc = meshing::marching_cubes(grey.values.data(), grey.geom, grey.iso);
    rows.clear();
    add_row(name, "MC (grey field)", mc, model, 0, 0);
    const Row ref = rows.back();
    std::printf("\n%s, level %.0f: MC grey field %zu triangles, mean %.4f max %.3f mm\n",
                name.c_str(), level, ref.triangles, ref.mean, ref.max);
    std::printf(
        "| sigma | size | distance | triangles | %% of MC | mean mm | max mm | min angle "
        "| CPU ms |\n|---|---|---|---|---|---|---|---|---|\n");
    for (double sigma : sigmas) {
      meshing::FieldOptions fo;
      fo.sigma_mm = sigma;
      const meshing::SurfaceField f = meshing::make_surface_field(mask, fo, &v, level);
      for (double size : sizes)
        for (double dist : dists) {
          meshing::DelaunayOptions d;
          d.facet_size_mm = size;
          d.facet_distance_mm = dist;
          const double t0 = cpu_s();
          const Mesh m = meshing::delaunay_surface(f.values, f.geom, f.iso, d);
          const double ms = (cpu_s() - t0) * 1e3;
          add_row(name, "sweep", m, model, 0, ms);
          const Row& r = rows.back();
          // The goal for the case: 1 mm: <= 10 % of MC's triangles at mean error <= MC's;
          // anisotropic: <= 25 %, mean <= 0.5 mm, max <= 3 mm; both: min angle >= 25 deg.
          const bool iso_case = o.spacing.x == o.spacing.z;
          const bool meets =
              r.min_angle >= 25 &&
              (iso_case ? r.mean <= ref.mean && 10 * r.triangles <= ref.triangles
                        : 4 * r.triangles <= ref.triangles && r.mean <= 0.5 && r.max <= 3);
          std::printf("| %.2f | %.0f | %.2f | %zu | %.1f | %.4f | %.3f | %.1f | %.0f |%s\n", sigma,
                      size, dist, r.triangles, 100.0 * r.triangles / ref.triangles, r.mean, r.max,
                      r.min_angle, ms, meets ? " meets the goal" : "");
          std::fflush(stdout);
        }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  bool vtk = true, graph = true;
  for (int a = 1; a < argc; ++a) {
    if (std::string(argv[a]) == "--no-vtk") vtk = false;
    if (std::string(argv[a]) == "--no-graph") graph = false;
    if (std::string(argv[a]) == "--sweep") {
      phantom::PhantomOptions iso;
      iso.matrix = 160;
      iso.slices = 100;
      iso.spacing = {1, 1, 1};
      sweep("1 mm isotropic", iso, {615, 560}, {0.0, 0.5, 1.0}, {6, 10}, {0.1, 0.2, 0.3, 0.4});
      sweep("1.5x1.5x8 mm", phantom::PhantomOptions{}, {560}, {1.5}, {6, 8, 10, 12},
            {0.2, 0.3, 0.4});
      return 0;
    }
  }
  const fs::path tmp =
      fs::temp_directory_path() / ("cathflow_bench_surface_" + std::to_string(getpid()));
  fs::create_directories(tmp);
  Throughput thr;
  double dl_cpu_per_phase = 0, dl_wall_per_phase = 0;

  struct Case {
    std::string name;
    phantom::PhantomOptions o;
    double level = 560;               // threshold of the LV mask
    double sigma = 0, alt_sigma = 0;  // the Delaunay rows' field smoothing (mm), and a second
    meshing::DelaunayOptions dopt;
    std::string settings;  // where the Delaunay settings come from
  };
  std::vector<Case> cases(3);
  // 1 mm isotropic, thresholded midway between the LV blood pool (1000) and the myocardium around
  // it (230): 615. Settings from the settings search (--sweep).
  cases[0].name = "1 mm isotropic, level 615";
  cases[0].o.matrix = 160;
  cases[0].o.slices = 100;
  cases[0].o.spacing = {1, 1, 1};
  cases[0].o.phases = 20;
  cases[0].level = 615;
  cases[0].sigma = 0.5;
  cases[0].alt_sigma = 1.0;
  cases[0].dopt.facet_size_mm = 6;
  cases[0].dopt.facet_distance_mm = 0.2;
  cases[0].settings = "sweep";
  // The same at the saved graphs' level 560 (chosen for 8 mm slices, where the base cap borders
  // darker tissue): the best mean within 10 % of MC's triangles is on the unsmoothed grey field.
  cases[2] = cases[0];
  cases[2].name = "1 mm isotropic, level 560";
  cases[2].level = 560;
  cases[2].sigma = 0.0;
  cases[2].dopt.facet_distance_mm = 0.3;
  // The saved graph's own settings, read from graphs/contrast_enhanced.json.
  cases[1].name = "1.5x1.5x8 mm";
  {
    const json gj = json::parse(
        std::ifstream(fs::path(CATHFLOW_SOURCE_DIR_BENCH) / "graphs/contrast_enhanced.json"));
    bool found = false;
    for (const auto& n : gj["nodes"])
      if (n["type"] == "meshing.DelaunaySurface") {
        const auto& p = n["params"];
        cases[1].sigma = p.value("sigma", 0.0);
        cases[1].alt_sigma = cases[1].sigma / 2;
        cases[1].dopt.facet_angle_deg = p.value("facet_angle", 30.0);
        cases[1].dopt.facet_size_mm = p.value("facet_size", 3.0);
        cases[1].dopt.facet_distance_mm = p.value("facet_distance", 0.3);
        found = true;
      }
    if (!found) {
      std::fprintf(stderr, "graphs/contrast_enhanced.json has no meshing.DelaunaySurface node\n");
      return 2;
    }
    cases[1].settings = "graph";
  }

  for (std::size_t ci = 0; ci < cases.size(); ++ci) {
    const Case& c = cases[ci];
    const phantom::HeartModel model(c.o);
    const int phase = 0;
    const Volume v = phantom::render_phase(model, phase);
    const LabelVolume mask = lv_mask(model, phase, v, c.level);
    const double level = mask.source_level;
    meshing::FieldOptions fo;
    fo.sigma_mm = c.sigma;
    const meshing::SurfaceField smooth = meshing::make_surface_field(mask, fo, &v, level);
    const meshing::SurfaceField grey = meshing::make_surface_field(mask, {}, &v, level);
    const meshing::SurfaceField binary = meshing::make_surface_field(mask, {});

    double t0 = cpu_s();
    const meshing::DelaunayOptions& dopt = c.dopt;
    const Mesh dl = meshing::delaunay_surface(smooth.values, smooth.geom, smooth.iso, dopt);
    const double dl_ms = (cpu_s() - t0) * 1e3;
    t0 = cpu_s();
    const Mesh mc_bin = meshing::marching_cubes(binary.values.data(), binary.geom, binary.iso);
    const double mcb_ms = (cpu_s() - t0) * 1e3;
    t0 = cpu_s();
    const Mesh mc = meshing::marching_cubes(grey.values.data(), grey.geom, grey.iso);
    const double mc_ms = (cpu_s() - t0) * 1e3;
    t0 = cpu_s();
    const Mesh dec = meshing::decimate(mc, dl.triangles.size());
    const double dec_ms = (cpu_s() - t0) * 1e3;
    add_row(c.name, "MC (binary mask)", mc_bin, model, phase, mcb_ms);
    add_row(c.name, "MC (grey field)", mc, model, phase, mc_ms);
    char label[160];
    std::snprintf(label, sizeof label,
                  "Delaunay (%s: grey, sigma %.2g, size %.3g, distance %.3g mm)",
                  c.settings.c_str(), c.sigma, dopt.facet_size_mm, dopt.facet_distance_mm);
    add_row(c.name, label, dl, model, phase, dl_ms);
    add_row(c.name, "MC + GH decimation", dec, model, phase, mc_ms + dec_ms);
    {
      meshing::DelaunayOptions finer = dopt;
      finer.facet_distance_mm = dopt.facet_distance_mm / 2;
      t0 = cpu_s();
      const Mesh dc = meshing::delaunay_surface(smooth.values, smooth.geom, smooth.iso, finer);
      std::snprintf(label, sizeof label, "Delaunay (finer: same sigma and size, distance %.3g mm)",
                    finer.facet_distance_mm);
      add_row(c.name, label, dc, model, phase, (cpu_s() - t0) * 1e3);
      meshing::FieldOptions fo2;
      fo2.sigma_mm = c.alt_sigma;
      const meshing::SurfaceField s2 = meshing::make_surface_field(mask, fo2, &v, level);
      t0 = cpu_s();
      const Mesh d2 = meshing::delaunay_surface(s2.values, s2.geom, s2.iso, dopt);
      std::snprintf(label, sizeof label, "Delaunay (sigma %.2g mm, same size/distance)",
                    c.alt_sigma);
      add_row(c.name, label, d2, model, phase, (cpu_s() - t0) * 1e3);
    }
    if (vtk) {
      const VtkResult vr = run_vtk(grey, dl.triangles.size(), tmp);
      if (vr.ok) {
        add_row(c.name, "VTK FE+sinc+quadric", vr.pipeline, model, phase, 0);
        if (ci == 0) {
          thr.fe_vps = grey.values.size() / vr.fe_s;
          thr.vtkmc_vps = grey.values.size() / vr.mc_s;
        }
      } else {
        std::printf("VTK peer failed (is python3-vtk9 installed?)\n");
      }
    }
    if (ci == 0) {
      double best = 1e9;
      for (int r = 0; r < 5; ++r) {
        const double w = wall_s();
        const Mesh m = meshing::marching_cubes(grey.values.data(), grey.geom, grey.iso);
        best = std::min(best, wall_s() - w);
      }
      thr.voxels = grey.values.size();
      thr.ours_vps = grey.values.size() / best;
    }
    if (ci == 1) {
      // Noisy binary volume: flip boundary voxels (p = 0.3) and add speckle (0.2 % of voxels).
      LabelVolume noisy = mask;
      std::mt19937_64 rng(5);
      std::uniform_real_distribution<double> u(0, 1);
      const auto& g = mask.geom;
      for (int k = 0; k < g.size[2]; ++k)
        for (int j = 1; j + 1 < g.size[1]; ++j)
          for (int i = 1; i + 1 < g.size[0]; ++i) {
            const std::size_t n = g.index(i, j, k);
            const bool edge = mask.labels[n] != mask.labels[n + 1] ||
                              mask.labels[n] != mask.labels[n - 1] ||
                              mask.labels[n] != mask.labels[n + g.size[0]] ||
                              mask.labels[n] != mask.labels[n - g.size[0]];
            if ((edge && u(rng) < 0.3) || u(rng) < 0.002) noisy.labels[n] = !noisy.labels[n];
          }
      meshing::FieldOptions nf;
      nf.sigma_mm = c.sigma;
      nf.preserve_volume = false;  // the speckle's voxels would count towards the LV's volume
      const meshing::SurfaceField f = meshing::make_surface_field(noisy, nf);
      t0 = cpu_s();
      const Mesh dn = meshing::delaunay_surface(f.values, f.geom, f.iso, dopt);
      const double dn_ms = (cpu_s() - t0) * 1e3;
      const meshing::SurfaceField fb = meshing::make_surface_field(noisy, {});
      const Mesh mn = meshing::marching_cubes(fb.values.data(), fb.geom, fb.iso);
      add_row("noisy binary", "MC (binary mask)", mn, model, phase, 0);
      add_row("noisy binary", "Delaunay (mask, sigma 1.5)", dn, model, phase, dn_ms);
      // Delaunay per phase on one core: the graph's settings over all 20 phases.
      double cpu = 0, wall = 0;
      for (int p = 0; p < model.phase_count(); ++p) {
        const Volume vp = phantom::render_phase(model, p);
        const LabelVolume mp = lv_mask(model, p, vp);
        const double w = wall_s(), cp = cpu_s();
        const meshing::SurfaceField fp = meshing::make_surface_field(mp, fo, &vp, mp.source_level);
        const Mesh m = meshing::delaunay_surface(fp.values, fp.geom, fp.iso, dopt);
        cpu += cpu_s() - cp;
        wall += wall_s() - w;
      }
      dl_cpu_per_phase = cpu / model.phase_count();
      dl_wall_per_phase = wall / model.phase_count();
    }
  }

  double g1 = 0, g2 = 0;
  if (graph) {
    const auto loaded =
        load_graph(fs::path(CATHFLOW_SOURCE_DIR_BENCH) / "graphs/contrast_enhanced.json");
    for (int threads : {1, 2}) {
      RunOptions ro;
      ro.threads = threads;
      ro.out_dir = tmp / ("graph_" + std::to_string(threads));
      const double w = wall_s();
      const RunResult rr = run_graph(loaded.graph, ro);
      (threads == 1 ? g1 : g2) = wall_s() - w;
      for (const char* id : {"phantom", "threshold", "surface", "metrics"})
        if (const NodeReport* nr = rr.node(id))
          std::printf("graph at %d thread(s): node %-9s total %.0f ms over %llu calls\n", threads,
                      id, nr->time_ms_total, static_cast<unsigned long long>(nr->calls));
      if (rr.status != RunStatus::Ok)
        std::printf("graph run failed at %d threads: %s\n", threads, rr.message.c_str());
    }
  }

  std::printf(
      "\nbench/surface_extraction — LV blood pool of the enhanced phantom (phase 0), errors "
      "vs the analytic surface (area-weighted samples, 1/mm^2)\n");
  std::printf(
      "machine: %u hardware threads, shared with other engineers compiling (1-minute load "
      "average %.2f); CPU times are thread CPU time\n\n",
      std::thread::hardware_concurrency(), load_average());
  std::printf(
      "| case | method | triangles | tri %% of MC | mean err mm | max err mm | min angle deg "
      "| volume err %% | components | CPU ms |\n|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    // Triangle share against marching cubes of the same case (grey field; binary when noisy).
    std::size_t mc_ref = 0;
    for (const Row& q : rows)
      if (q.case_name == r.case_name &&
          q.method == (r.case_name == "noisy binary" ? "MC (binary mask)" : "MC (grey field)"))
        mc_ref = q.triangles;
    std::printf("| %s | %s | %zu | %.1f | %.3f | %.3f | %.1f | %+.2f | %zu | %.0f |\n",
                r.case_name.c_str(), r.method.c_str(), r.triangles,
                mc_ref ? 100.0 * r.triangles / mc_ref : 100.0, r.mean, r.max, r.min_angle,
                r.vol_err, r.components, r.ms);
  }
  // Marching cubes' error on the grey field of a case (for the note on the threshold level).
  auto mc_mean = [&](const char* case_name) {
    for (const Row& q : rows)
      if (q.case_name == case_name && q.method == "MC (grey field)") return q.mean;
    return 0.0;
  };
  std::printf(
      "\nThe 1 mm goal row is level 615, midway between the LV blood (1000) and the myocardium "
      "that\nwalls it (230): the level where a partial-volume voxel is half blood, so the "
      "iso-surface sits on\nthe true wall. At the saved graphs' level 560 (chosen for the 8 mm "
      "slices, whose base cap borders\ndarker tissue) the iso-surface itself lies outside the "
      "wall: marching cubes' own error grows\n(grey field %.3f -> %.3f mm here), and the finer "
      "Delaunay row shows whether resolution closes\nthe gap to MC or the level's bias "
      "dominates.\n",
      mc_mean("1 mm isotropic, level 615"), mc_mean("1 mm isotropic, level 560"));
  std::printf("\n| speed | value | goal |\n|---|---|---|\n");
  std::printf(
      "| Delaunay per phase, one core (20 phases, 1.5x1.5x8 mm, field + mesh) | %.3f s CPU "
      "(%.3f s wall) | <= 0.5 s |\n",
      dl_cpu_per_phase, dl_wall_per_phase);
  if (graph)
    std::printf(
        "| contrast_enhanced.json, 20 phases: 1 thread / 2 threads | %.2f s / %.2f s = %.2fx "
        "| >= 1.7x |\n",
        g1, g2, g2 > 0 ? g1 / g2 : 0.0);
  std::printf(
      "| marching cubes throughput, %zu-voxel grey field (best of 5) | ours %.1f Mvox/s; "
      "vtkFlyingEdges3D %.1f Mvox/s (ratio %.2f); vtkMarchingCubes %.1f Mvox/s (ratio %.2f) "
      "| — |\n",
      thr.voxels, thr.ours_vps / 1e6, thr.fe_vps / 1e6,
      thr.fe_vps > 0 ? thr.ours_vps / thr.fe_vps : 0.0, thr.vtkmc_vps / 1e6,
      thr.vtkmc_vps > 0 ? thr.ours_vps / thr.vtkmc_vps : 0.0);
  fs::remove_all(tmp);
  return 0;
}
