// Tests of the io nodes inside graphs (io.Phantom, io.DicomSeries, io.NiftiVolume, the mesh
// writers and reader) and of the `cathflow phantom` / `cathflow dicom-info` commands.
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/io/mesh_files.hpp"
#include "nodes/io/nifti_volume.hpp"
#include "nodes/io/phantom_dicom.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
namespace fs = std::filesystem;

namespace {

struct Collected {
  RunResult result;
  std::vector<SinkRecord> records;
  std::vector<Volume> volumes;  // copies of Volume payloads, by record (payloads die with the run)
};

Collected run_with_sink(Graph& g, const std::string& from, const fs::path& out = {},
                        int threads = 0) {
  g.add_node("sink", "core.Sink", json{{"keep_payloads", 1000}, {"write", false}});
  g.add_link(from, "sink.in");
  RunOptions o;
  o.out_dir = out;
  o.threads = threads;
  Executor ex(g, o);
  Collected c;
  c.result = ex.run();
  c.records = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
  std::sort(c.records.begin(), c.records.end(),
            [](const SinkRecord& a, const SinkRecord& b) { return a.seq < b.seq; });
  for (const auto& r : c.records)
    c.volumes.push_back(r.type == "Volume" ? *static_cast<const Volume*>(r.payload) : Volume{});
  return c;
}

phantom::PhantomOptions small_phantom() {
  phantom::PhantomOptions o;
  o.phases = 4;
  o.matrix = 64;
  o.slices = 6;
  o.spacing = {4, 4, 12};
  return o;
}

}  // namespace

TEST_CASE("io.Phantom emits one volume per phase as a set and writes truth.json",
          "[nodes][phantom]") {
  const fs::path out = test::temp_dir("node_phantom");
  Graph g;
  g.add_node("ph", "io.Phantom",
             json{{"phases", 4}, {"matrix", 64}, {"slices", 6}, {"spacing", {4, 4, 12}}});
  auto c = run_with_sink(g, "ph.volume", out);
  INFO(c.result.message);
  REQUIRE(c.result.status == RunStatus::Ok);
  REQUIRE(c.records.size() == 4);
  const phantom::HeartModel model(small_phantom());
  for (int p = 0; p < 4; ++p) {
    const auto& r = c.records[static_cast<std::size_t>(p)];
    CHECK(r.seq == static_cast<std::uint64_t>(p));
    CHECK(r.set_index == p);
    CHECK(r.set_size == 4);
    CHECK(r.type == "Volume");
    const Volume& v = c.volumes[static_cast<std::size_t>(p)];
    CHECK(v.cine.phase_index == p);
    CHECK(v.voxels == phantom::render_phase(model, p).voxels);
  }
  REQUIRE(fs::exists(out / "truth.json"));
  const auto truth = nlohmann::ordered_json::parse(test::read_text(out / "truth.json"));
  CHECK(truth["format"] == "cathflow-phantom-truth");
  CHECK(truth["phases"].size() == 4);
  // The source renders phases in batches of one per worker thread: the same volumes, in the
  // same order, at any thread count (3 threads: a batch of 3, then 1).
  for (int threads : {1, 3}) {
    Graph gt;
    gt.add_node("ph", "io.Phantom",
                json{{"phases", 4}, {"matrix", 64}, {"slices", 6}, {"spacing", {4, 4, 12}}});
    auto ct = run_with_sink(gt, "ph.volume", {}, threads);
    INFO(threads << " threads: " << ct.result.message);
    REQUIRE(ct.result.status == RunStatus::Ok);
    REQUIRE(ct.records.size() == 4);
    for (int p = 0; p < 4; ++p) {
      CHECK(ct.records[static_cast<std::size_t>(p)].set_index == p);
      CHECK(ct.volumes[static_cast<std::size_t>(p)].voxels ==
            c.volumes[static_cast<std::size_t>(p)].voxels);
    }
  }
  // Bad params are refused before anything runs.
  Graph bad;
  bad.add_node("ph", "io.Phantom", json{{"contrast", "glowing"}});
  CHECK(!bad.validate().empty());
}

TEST_CASE("io.DicomSeries reads the phantom's DICOM as a set of phase volumes", "[nodes][dicom]") {
  const fs::path dir = test::temp_dir("node_dicom");
  const phantom::HeartModel model(small_phantom());
  io::write_phantom(model, dir);
  Graph g;
  g.add_node("rd", "io.DicomSeries", json{{"path", (dir / "dicom").string()}});
  auto c = run_with_sink(g, "rd.volume");
  INFO(c.result.message);
  REQUIRE(c.result.status == RunStatus::Ok);
  REQUIRE(c.records.size() == 4);
  for (int p = 0; p < 4; ++p) {
    const Volume& v = c.volumes[static_cast<std::size_t>(p)];
    CHECK(c.records[static_cast<std::size_t>(p)].set_size == 4);
    CHECK(v.cine.trigger_time_ms == Approx(model.trigger_time_ms(p)));
    CHECK(max_abs_diff(v.geom.index_to_patient, model.geometry().index_to_patient) < 1e-6);
    CHECK(v.voxels == phantom::render_phase(model, p).voxels);
  }
  // A missing folder fails the node with the path in the message.
  Graph g2;
  g2.add_node("rd", "io.DicomSeries", json{{"path", (dir / "nope").string()}});
  auto c2 = run_with_sink(g2, "rd.volume");
  CHECK(c2.result.status == RunStatus::Error);
  CHECK(c2.result.failed_node == "rd");
  CHECK_THAT(c2.result.message, Catch::Contains("nope") && Catch::Contains("does not exist"));
}

TEST_CASE("NIfTI: 4-D round trip keeps voxels and LPS geometry", "[nodes][nifti]") {
  const fs::path dir = test::temp_dir("node_nifti");
  auto o = small_phantom();
  o.oblique = true;
  const phantom::HeartModel model(o);
  std::vector<Volume> vols;
  for (int p = 0; p < 4; ++p) vols.push_back(phantom::render_phase(model, p));
  io::write_nifti(dir / "cine.nii.gz", vols, model.nominal_interval_ms() / 4);
  io::NiftiInfo info;
  const auto back = io::read_nifti(dir / "cine.nii.gz", &info);
  CHECK(info.transform == "sform (code 1)");
  REQUIRE(back.size() == 4);
  CHECK(max_abs_diff(back[0].geom.index_to_patient, model.geometry().index_to_patient) < 1e-3);
  CHECK(back[2].voxels == vols[2].voxels);
  CHECK(back[3].cine.trigger_time_ms == Approx(3 * model.nominal_interval_ms() / 4).epsilon(1e-5));
  Graph g;
  g.add_node("nii", "io.NiftiVolume", json{{"path", (dir / "cine.nii.gz").string()}});
  auto c = run_with_sink(g, "nii.volume");
  REQUIRE(c.result.status == RunStatus::Ok);
  REQUIRE(c.records.size() == 4);
  CHECK(c.records[1].set_size == 4);
  CHECK(c.volumes[1].voxels == vols[1].voxels);
  // A patient point maps to the same voxel both ways.
  const Vec3 p = model.to_patient({5, 3, 30});
  const Vec3 a = inverse(back[0].geom.index_to_patient).transform_point(p);
  const Vec3 b = inverse(model.geometry().index_to_patient).transform_point(p);
  CHECK(norm(a - b) < 1e-4);
  CHECK_THROWS_WITH(io::read_nifti(dir / "missing.nii"), Catch::Contains("missing.nii"));
}

TEST_CASE("mesh nodes: series reader feeds the series writer and the per-phase writer",
          "[nodes][mesh]") {
  const fs::path dir = test::temp_dir("node_mesh");
  MeshSeries s;
  s.nominal_interval_ms = 800;
  for (int p = 0; p < 3; ++p) {
    auto m = std::make_shared<Mesh>();
    const double r = 10 + p;
    m->vertices = {{r, 0, 0}, {0, r, 0}, {0, 0, r}, {0, 0, 0}};
    m->triangles = {{0, 1, 2}, {0, 3, 1}, {1, 3, 2}, {2, 3, 0}};
    m->phase_index = p;
    m->phase_count = 3;
    m->trigger_time_ms = p * 250.0;
    s.trigger_times_ms.push_back(p * 250.0);
    s.phases.push_back(m);
  }
  io::write_mesh_series(dir / "in", s, io::MeshFormat::Off);
  Graph g;
  g.add_node("rd", "io.MeshSeriesReader", json{{"folder", (dir / "in").string()}});
  g.add_node("ws", "io.MeshSeriesWriter", json{{"folder", "series_out"}, {"format", "vtk"}});
  g.add_node("wm", "io.MeshWriter", json{{"path", "single/m_{phase}.stl"}});
  g.add_link("rd.series", "ws.series");
  g.add_link("rd.mesh", "wm.mesh");
  RunOptions o;
  o.out_dir = dir / "out";
  const RunResult r = run_graph(g, o);
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const MeshSeries back = io::read_mesh_series(dir / "out" / "series_out");
  REQUIRE(back.phases.size() == 3);
  CHECK(enclosed_volume_mm3(*back.phases[2]) == Approx(enclosed_volume_mm3(*s.phases[2])));
  for (int p = 0; p < 3; ++p)
    CHECK(fs::exists(dir / "out" / "single" / ("m_0" + std::to_string(p) + ".stl")));
  // Without a {phase} placeholder, a second mesh is refused instead of overwriting the first.
  Graph g2;
  g2.add_node("rd", "io.MeshSeriesReader", json{{"folder", (dir / "in").string()}});
  g2.add_node("wm", "io.MeshWriter", json{{"path", "one.ply"}});
  g2.add_link("rd.mesh", "wm.mesh");
  const RunResult r2 = run_graph(g2, o);
  CHECK(r2.status == RunStatus::Error);
  CHECK_THAT(r2.message, Catch::Contains("one.ply") && Catch::Contains("{phase}"));
}

TEST_CASE("cathflow phantom and dicom-info", "[cli]") {
  const fs::path dir = test::temp_dir("cli_phantom");
  auto r = test::cathflow_cli(
      "phantom --out " + test::shell_quote(dir.string()) +
      " --phases 3 --slices 4 --matrix 48 --spacing 5,5,10 --oblique --contrast unenhanced");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("wrote 12 DICOM files"));
  CHECK(fs::exists(dir / "truth.json"));
  r = test::cathflow_cli("dicom-info " + test::shell_quote((dir / "dicom").string()) + " --json");
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.output);
  REQUIRE(j["series"].size() == 1);
  CHECK(j["series"][0]["phases"] == 3);
  CHECK(j["series"][0]["slices"] == 4);
  CHECK(j["series"][0]["complete"] == true);
  CHECK(j["series"][0]["patient_position"] == "HFS");
  // Where the images lie in patient mm: a box holding its centre, and the slice order.
  const auto& js = j["series"][0];
  for (int a = 0; a < 3; ++a) {
    CHECK(js["bounds_mm"]["min"][a].get<double>() <= js["centre_mm"][a].get<double>());
    CHECK(js["centre_mm"][a].get<double>() <= js["bounds_mm"]["max"][a].get<double>());
  }
  CHECK(js["slice_order"]["first_position_mm"].get<double>() <
        js["slice_order"]["last_position_mm"].get<double>());
  r = test::cathflow_cli("dicom-info " + test::shell_quote((dir / "dicom").string()));
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("3 phases x 4 slices") &&
                           Catch::Contains("TriggerTime (0018,1060)") &&
                           Catch::Contains("bounds (mm)") && Catch::Contains("centre (mm)") &&
                           Catch::Contains("slice order  by n.IPP ascending"));
  // Bad usage: exit 2 with a message naming the option.
  r = test::cathflow_cli("phantom --out " + test::shell_quote(dir.string()) + " --spacing 1,x,2");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.output, Catch::Contains("--spacing") && Catch::Contains("'x' is not a number"));
  r = test::cathflow_cli("phantom --out " + test::shell_quote(dir.string()) + " --phases 0");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.output, Catch::Contains("phases"));
  r = test::cathflow_cli("dicom-info " + test::shell_quote((dir / "absent").string()));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.output, Catch::Contains("absent") && Catch::Contains("does not exist"));
}

TEST_CASE("NIfTI reader agrees with dcm2niix's conversion of the phantom (independent LPS check)",
          "[nodes][nifti]") {
  const auto probe = test::run_command("dcm2niix -v 2>&1");
  if (probe.output.find("dcm2nii") == std::string::npos) {
    WARN("skipped: dcm2niix is not installed");
    return;
  }
  const fs::path dir = test::temp_dir("nifti_dcm2niix");
  auto o = small_phantom();
  o.oblique = true;
  o.phases = 2;
  const phantom::HeartModel model(o);
  io::write_phantom(model, dir);
  fs::create_directories(dir / "nii");
  const auto r = test::run_command("dcm2niix -z n -b n -f cine -o " +
                                   test::shell_quote((dir / "nii").string()) + " " +
                                   test::shell_quote((dir / "dicom").string()));
  INFO(r.output);
  REQUIRE(fs::exists(dir / "nii" / "cine.nii"));
  io::NiftiInfo info;
  const auto nv = io::read_nifti(dir / "nii" / "cine.nii", &info);
  REQUIRE(nv.size() == 2);
  const Volume truth = phantom::render_phase(model, 1);
  const Mat4 to_truth = inverse(truth.geom.index_to_patient);
  // Every voxel centre of dcm2niix's image lands on a voxel centre of ours with the same value.
  const auto& g = nv[1].geom;
  int checked = 0, equal = 0;
  for (int k = 0; k < g.size[2]; ++k)
    for (int j = 0; j < g.size[1]; j += 3)
      for (int i = 0; i < g.size[0]; i += 3) {
        const Vec3 q = to_truth.transform_point(g.to_patient({double(i), double(j), double(k)}));
        const int a = int(std::lround(q.x)), b = int(std::lround(q.y)), c = int(std::lround(q.z));
        REQUIRE(std::abs(q.x - a) < 1e-3);
        REQUIRE(std::abs(q.y - b) < 1e-3);
        REQUIRE(std::abs(q.z - c) < 1e-3);
        ++checked;
        equal += nv[1].at(i, j, k) == truth.at(a, b, c);
      }
  CHECK(checked > 500);
  CHECK(equal == checked);
}
