// graphs/procedure.json — the main job: the whole simulated procedure through the CLI, as
// scripts/main-job.sh runs it, and every output it promises: mesh series (PLY and VTK), overlay
// video and key frames, report.html / report.json with the figures of each issue, within the goals
// of the issues that own them (figures whose goals belong to still-open work are checked for
// presence and printed).
#include <catch2/catch.hpp>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

using namespace cathflow::test;
using json = nlohmann::json;

namespace {

std::size_t count_files(const std::filesystem::path& dir, const std::string& ext) {
  std::size_t n = 0;
  if (!std::filesystem::exists(dir)) return 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ext && std::filesystem::file_size(e.path()) > 0) ++n;
  return n;
}

const json& goal(const json& rep, const std::string& id) {
  for (const auto& g : rep["goals"])
    if (g["id"] == id) return g;
  FAIL("report.json has no goal '" << id << "'");
  static json none;
  return none;
}

}  // namespace

TEST_CASE("graphs/procedure.json runs the whole procedure and writes the report") {
  for (const char* folder : {"nodes_io", "nodes_render", "nodes_report", "nodes_devices"})
    if (!std::filesystem::exists(binary_dir() / "lib" /
                                 (std::string("libcathflow_") + folder + ".so"))) {
      WARN("skipped: this build lacks " << folder);
      return;
    }
  const auto out = temp_dir("procedure_graph");
  const auto t0 = std::chrono::steady_clock::now();
  // glibc's checking allocator (when installed) turns a double free anywhere in the process into
  // an abort: the run once double-freed EGL thread state at exit (render nodes calling EGL from
  // TBB workers), which plain malloc noticed only sometimes. Not under ASan (it has its own).
  std::string env;
#if !defined(__SANITIZE_ADDRESS__)
  const char* debug_malloc = "/lib/x86_64-linux-gnu/libc_malloc_debug.so.0";
  if (std::filesystem::exists(debug_malloc))
    env = std::string("LD_PRELOAD=") + debug_malloc + " MALLOC_CHECK_=3 ";
#endif
  const auto r = run_command(env + shell_quote((binary_dir() / "bin/cathflow").string()) + " run " +
                             shell_quote((source_dir() / "graphs/procedure.json").string()) +
                             " --out " + shell_quote(out.string()) + " --report " +
                             shell_quote((out / "run.json").string()));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(r.output.substr(r.output.size() > 4000 ? r.output.size() - 4000 : 0));
  REQUIRE(r.exit_code == 0);
  WARN("graphs/procedure.json: " << secs << " s wall");

  // Files.
  REQUIRE(count_files(out / "meshes", ".ply") == 20);
  REQUIRE(count_files(out / "meshes_vtk", ".vtk") == 20);
  REQUIRE(std::filesystem::exists(out / "meshes" / "series.json"));
  REQUIRE(std::filesystem::file_size(out / "overlay.avi") > 10000);
  REQUIRE(count_files(out / "frames", ".png") >= 9);
  REQUIRE(std::filesystem::exists(out / "truth.json"));
  const std::string html = read_text(out / "report.html");
  REQUIRE_THAT(html, Catch::Contains("data:image/png;base64,"));
  for (const char* png : {"volume_curve.png", "surfaces.png", "fig_series.png", "fig_filter_0.png",
                          "fig_filter_2.png", "fig_filter_4.png", "overlay_keyframe_1.png"})
    REQUIRE(std::filesystem::file_size(out / "report_files" / png) > 2000);
  // Nothing half-written left behind.
  for (const auto& e : std::filesystem::recursive_directory_iterator(out)) {
    const std::string name = e.path().filename().string();
    REQUIRE(name.find(".partial") == std::string::npos);
    REQUIRE(name.find(".tmp") == std::string::npos);
  }

  const json rep = json::parse(read_text(out / "report.json"));
  // Volumes and EF of the path that feeds the overlay (issue 4's goals).
  REQUIRE(rep["volumes"].size() == 20);
  REQUIRE(goal(rep, "delaunay.volume_error")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.ef_error")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.closed_manifold")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.triangle_ratio")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.mean_error")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.max_error")["pass"] == true);
  REQUIRE(goal(rep, "delaunay.min_angle")["pass"] == true);
  REQUIRE(goal(rep, "mc_decimated.volume_error")["pass"] == true);
  REQUIRE(rep["surfaces"]["marching_cubes"]["meshes"] == 20);
  // The unenhanced path (issue 6): present; its volume goals are printed.
  REQUIRE(rep["surfaces"]["serial_sections"]["meshes"] == 20);
  WARN("serial sections: worst volume error "
       << goal(rep, "serial_sections.volume_error")["value"] << " %, EF error "
       << goal(rep, "serial_sections.ef_error")["value"] << " points");
  // Registration: the fiducials' correction recovers the 2.0 mm / 1.5 mm motion they encode.
  REQUIRE(rep["registration"]["fiducial_rms_px"].get<double>() < 0.5);
  REQUIRE(rep["registration"]["correction_translation_mm"].get<double>() ==
          Approx(2.5).margin(0.3));
  // ECG (issue 9's goals on the synthetic ECG).
  REQUIRE(goal(rep, "rpeaks.sensitivity")["pass"] == true);
  REQUIRE(goal(rep, "rpeaks.positive_predictivity")["pass"] == true);
  REQUIRE(goal(rep, "rpeaks.latency_p95")["pass"] == true);
  REQUIRE(goal(rep, "cardiac_phase.exact")["pass"] == true);
  REQUIRE(rep["cardiac_phase"]["within_one_percent"].get<double>() >= 99.9);
  // Overlay timing (issue 10's goal is a benchmark's): present and printed.
  REQUIRE(rep["overlay"]["frames"].get<double>() == 300);
  WARN("overlay: " << rep["overlay"]["render_ms_mean"] << " ms per frame, "
                   << rep["overlay"]["sustainable_fps"] << " frames/s on this machine");
  // Each node's time.
  REQUIRE(rep["nodes"].size() >= 40);
  const json run = json::parse(read_text(out / "run.json"));
  REQUIRE(run["status"] == "ok");
}
