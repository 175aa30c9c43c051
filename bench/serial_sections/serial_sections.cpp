// bench/serial_sections — speed of the Boissonnat serial-section reconstruction on the goal's
// case: the phantom LV cut by 12 short-axis planes from apex to base, 20 phases, one contour per
// slice (the exact sections, at the snakes' density: 16 control points x 10 samples), all 20
// phases reconstructed as the graph does (phases in parallel on TBB, 2 threads here), plus the
// contour filter (2 passes) before it. Reports the wall time, triangles per mesh and volume error,
// and the same for VTK's vtkVoxelContoursToSurfaceFilter on the same contours (the peer), with the
// ratio. Usage: bench_serial_sections [points_per_contour=160] [threads=2] [repeats=5]
#include "nodes/meshing/serial_sections.hpp"

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "core/phantom/phantom_sections.hpp"
#include "core/types/contour.hpp"
#include "core/types/mesh.hpp"
#include "nodes/meshing/contour_filter.hpp"
#include "nodes/meshing/mesh_analysis.hpp"

using namespace cathflow;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 160;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 2;
  const int repeats = argc > 3 ? std::atoi(argv[3]) : 5;
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  phantom::PhantomOptions po;  // 12 slices of 8 mm, 20 phases
  const phantom::HeartModel model(po);
  const int np = model.phase_count();
  std::vector<ContourStack> stacks;
  std::size_t slices = 0;
  for (int p = 0; p < np; ++p) {
    stacks.push_back(phantom::lv_sections_even(model, p, 12, n));
    slices += stacks.back().slices.size();
  }
  std::vector<Mesh> meshes(np);
  meshing::ContourFilterOptions fo;
  fo.iterations = 2;
  double best = 1e9, best_filter = 1e9;
  for (int r = 0; r < repeats; ++r) {
    const double t0 = now_s();
    tbb::parallel_for(0, np, [&](int p) {
      meshes[p] = meshing::serial_section_surface(stacks[p], meshing::SerialSectionOptions{});
    });
    best = std::min(best, now_s() - t0);
    const double t1 = now_s();
    tbb::parallel_for(0, np, [&](int p) {
      const ContourStack f = meshing::gaussian_contour_filter(stacks[p], fo);
      meshes[p] = meshing::serial_section_surface(f, meshing::SerialSectionOptions{});
    });
    best_filter = std::min(best_filter, now_s() - t1);
  }
  // Quality of what was timed (last run: filtered).
  std::vector<Mesh> plain(np);
  double tri = 0, worst_vol = 0;
  bool valid = true;
  for (int p = 0; p < np; ++p) {
    plain[p] = meshing::serial_section_surface(stacks[p], meshing::SerialSectionOptions{});
    tri += plain[p].triangles.size();
    const auto t = meshing::analyse_topology(plain[p]);
    valid = valid && t.closed() && t.manifold() && t.oriented();
    worst_vol = std::max(
        worst_vol, std::abs(enclosed_volume_mm3(plain[p]) / 1000 / model.lv_volume_ml(p) - 1));
  }
  tri /= np;
  std::printf(
      "bench_serial_sections: phantom LV, %d phases, %zu slices in all (%.1f per phase), "
      "%d points per contour, %d thread(s), best of %d\n",
      np, slices, double(slices) / np, n, threads, repeats);
  std::printf(
      "  cathflow serial sections: %.3f s for all %d phases (%.1f ms per mesh), %.0f "
      "triangles per mesh, closed+manifold %s, worst volume error %.2f %%\n",
      best, np, 1000 * best / np, tri, valid ? "yes" : "NO", 100 * worst_vol);
  std::printf("  with the contour filter (2 passes) first: %.3f s\n", best_filter);

  // The VTK peer on the same contours, in the heart frame (axial slices, integer-free z).
  const auto dir = std::filesystem::temp_directory_path() / "cathflow_bench_serial_sections";
  std::filesystem::create_directories(dir);
  const auto file = dir / "contours.txt";
  {
    std::ofstream f(file);
    for (int p = 0; p < np; ++p)
      for (const auto& sl : stacks[p].slices)
        for (const auto& q : sl.contours[0].samples) {
          const Vec3 h = model.to_heart(q);
          f << p << ' ' << sl.slice_index << ' ' << h.x << ' ' << h.y << ' ' << h.z << '\n';
        }
  }
  const auto res = dir / "peer.json";
  const std::string cmd = "/usr/bin/python3 " + std::string(CATHFLOW_BENCH_DIR) + "/vtk_peer.py " +
                          file.string() + " > " + res.string();
  if (std::system(cmd.c_str()) != 0) {
    std::printf("  VTK peer failed (is python3-vtk9 installed?)\n");
    return 0;
  }
  std::ifstream in(res);
  const auto j = nlohmann::json::parse(in);
  const double ps = j["seconds"].get<double>();
  double pworst = 0;
  for (int p = 0; p < np && p < int(j["volumes_ml"].size()); ++p)
    pworst =
        std::max(pworst, std::abs(j["volumes_ml"][p].get<double>() / model.lv_volume_ml(p) - 1));
  std::printf(
      "  VTK vtkVoxelContoursToSurfaceFilter (1 thread, Python): %.3f s, %.0f triangles "
      "per mesh, worst volume error %.2f %%\n",
      ps, j["triangles_per_mesh"].get<double>(), 100 * pworst);
  std::printf("  ratio (VTK time / cathflow time): %.2f\n", ps / best);
  std::printf("  (machine shared with other engineers compiling: figures are noisy)\n");
  return 0;
}
