// Node-level tests: small graphs built with core's Graph and run by the Executor. The whole
// chain (DicomToPatient, PatientToTable, TableTransfer, TrackedPose, CArmProjection, Compose)
// gives the same projection as the direct math and follows a table motion; frame mismatches,
// bad calibration files and bad params fail with messages naming node, file and frames;
// CArmProjection reads the real angiogram; FiducialCorrection recovers the documented example.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <mutex>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/types/volume.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/registration/rigid.hpp"
#include "nodes/registration/simulation.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

// Test-only sources: what they emit is set by the test before the run.
std::mutex g_mutex;
std::vector<Volume> g_volumes;
std::vector<Pose> g_poses;

class TestVolumeSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test_registration.Volumes", "Emits the test's volumes (test only).")
        .source()
        .output("volume", "Volume", "the volumes");
  }
  bool generate(Context& ctx) override {
    std::vector<Volume> v;
    {
      std::lock_guard lock(g_mutex);
      v = g_volumes;
    }
    for (auto& vol : v) ctx.emit("volume", std::make_shared<const Volume>(vol));
    return false;
  }
};
CATHFLOW_REGISTER_NODE(TestVolumeSource);

class TestPoseSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test_registration.Poses", "Emits the test's poses in order (test only).")
        .source()
        .output("pose", "Pose", "the poses");
  }
  bool generate(Context& ctx) override {
    std::vector<Pose> v;
    {
      std::lock_guard lock(g_mutex);
      v = g_poses;
    }
    std::uint64_t seq = 0;
    for (auto& p : v) {
      EmitMeta meta;
      meta.timestamp_ns = p.timestamp_ns;
      meta.seq = seq++;
      ctx.emit("pose", std::make_shared<const Pose>(p), meta);
    }
    return false;
  }
};
CATHFLOW_REGISTER_NODE(TestPoseSource);

std::string transform_json(const Transform& t) {
  const Mat4& m = t.matrix;
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "{\"from\": \"%s\", \"to\": \"%s\", \"translation\": [%.17g, %.17g, %.17g], "
                "\"rotation_matrix\": [[%.17g, %.17g, %.17g], [%.17g, %.17g, %.17g], [%.17g, "
                "%.17g, %.17g]]}",
                t.from.c_str(), t.to.c_str(), m(0, 3), m(1, 3), m(2, 3), m(0, 0), m(0, 1), m(0, 2),
                m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2));
  return buf;
}

// Writes the suite's calibration (scanner -> table, table transfer, marker calibrations).
std::filesystem::path write_suite_calibration(const SimulatedSuite& s,
                                              const std::filesystem::path& dir) {
  const auto path = dir / "suite.json";
  std::ofstream f(path);
  f << "{\"format\": \"cathflow-calibration\", \"version\": 1, \"date\": \"2026-12-13\",\n"
       " \"units\": {\"length\": \"mm\"},\n \"transforms\": [\n  "
    << transform_json(s.scanner_to_mr_table) << ",\n  " << transform_json(s.mr_to_xray_table)
    << ",\n  " << transform_json(s.table_marker_to_table) << ",\n  "
    << transform_json(s.carm_marker_to_carm) << "]}\n";
  return path;
}

Pose make_pose(const Transform& t, const char* tool, std::int64_t t_ns) {
  Pose p;
  p.transform = t;
  p.tool = tool;
  p.timestamp_ns = t_ns;
  return p;
}

Volume suite_volume(const SimulatedSuite& s, const char* position) {
  Volume v;
  v.geom = s.mri;
  v.voxels.assign(8, 0.0f);  // the geometry is what matters here
  v.cine.patient_position = position;
  return v;
}

// The chain graph; `swap` connects TableTransfer and PatientToTable the wrong way round.
Graph chain_graph(const std::filesystem::path& cal, bool swap = false) {
  Graph g;
  g.add_node("mri", "test_registration.Volumes");
  g.add_node("poses", "test_registration.Poses");
  g.add_node("image", "registration.DicomToPatient");
  g.add_node("position", "registration.PatientToTable", json{{"calibration", cal.string()}});
  g.add_node("transfer", "registration.TableTransfer", json{{"calibration", cal.string()}});
  g.add_node("tracking", "registration.TrackedPose", json{{"calibration", cal.string()}});
  g.add_node("carm", "registration.CArmProjection",
             json{{"primary_angle", 30.0}, {"secondary_angle", 15.0}});
  g.add_node("chain", "registration.Compose", json{{"expect_from", "mri_image"}});
  g.add_node("sink", "core.Sink", json{{"keep_payloads", 1000}});
  g.add_link("mri.volume", "image.volume");
  g.add_link("mri.volume", "position.volume");
  g.add_link("poses.pose", "tracking.pose");
  g.add_link("image.transform", "chain.t1");
  g.add_link(swap ? "transfer.transform" : "position.transform", "chain.t2");
  g.add_link(swap ? "position.transform" : "transfer.transform", "chain.t3");
  g.add_link("tracking.transform", "chain.t4");
  g.add_link("carm.projection", "chain.projection");
  g.add_link("chain.projection", "sink.in");
  return g;
}

std::vector<const Projection*> projections(const Executor& ex, const char* sink) {
  auto* s = dynamic_cast<SinkNode*>(ex.node(sink));
  REQUIRE(s);
  std::vector<const Projection*> out;
  for (const auto& r : s->records()) {
    REQUIRE(r.type == "Projection");
    out.push_back(static_cast<const Projection*>(r.payload));
  }
  return out;
}

double max_pixel_difference(const Projection& a, const Projection& b) {
  double worst = 0;
  for (const Vec3 ijk :
       {Vec3{0, 0, 0}, Vec3{127.5, 127.5, 5.5}, Vec3{10, 240, 11}, Vec3{255, 3, 2}}) {
    const auto p = a.project(ijk), q = b.project(ijk);
    worst = std::max({worst, std::abs(p[0] - q[0]), std::abs(p[1] - q[1])});
  }
  return worst;
}

}  // namespace

TEST_CASE("the registration graph equals the direct chain and follows a table motion",
          "[registration][nodes]") {
  const SimulatedSuite s = default_simulated_suite(30, 15);
  const auto dir = test::temp_dir("reg_nodes_chain");
  const auto cal = write_suite_calibration(s, dir);
  // The table moves 10 mm toward its foot end (and the tracker sees it) after two samples.
  Transform moved = s.table_pose;
  // (table frame point p now sits where p + (0, 0, -10) was: pose' = pose C_t^-1 Tr C_t)
  moved.matrix = s.table_pose.matrix * inverse(s.table_marker_to_table.matrix) *
                 Mat4::translation({0, 0, -10}) * s.table_marker_to_table.matrix;
  const Projection truth = suite_projection(s, s.table_pose, s.carm_pose, "mri_image");
  const Projection after = suite_projection(s, moved, s.carm_pose, "mri_image");
  // The motion shows: 10 mm along the table axis at LAO 30 / CRA 15 moves the image a lot.
  CHECK(max_pixel_difference(truth, after) > 20);
  for (const bool move : {false, true})
    for (int threads : {1, 2}) {
      INFO("threads " << threads << (move ? ", table moves" : ", table still"));
      {
        std::lock_guard lock(g_mutex);
        g_volumes = {suite_volume(s, "HFS")};
        g_poses = {make_pose(s.table_pose, "xray_table", 1'000'000),
                   make_pose(s.carm_pose, "carm", 2'000'000),
                   make_pose(s.table_pose, "xray_table", 40'000'000),
                   make_pose(s.carm_pose, "carm", 41'000'000)};
        if (move) g_poses.push_back(make_pose(moved, "xray_table", 80'000'000));
      }
      RunOptions opts;
      opts.threads = threads;
      Executor ex(chain_graph(cal), opts);
      const RunResult r = ex.run();
      INFO(r.message);
      REQUIRE(r.status == RunStatus::Ok);
      const auto got = projections(ex, "sink");
      REQUIRE(!got.empty());
      // Every emitted chain is complete and correct for the poses held when it was composed;
      // the last one follows the latest pose.
      for (const Projection* p : got) {
        CHECK(p->from == "mri_image");
        CHECK(std::min(max_pixel_difference(*p, truth), max_pixel_difference(*p, after)) <= 1e-6);
      }
      CHECK(max_pixel_difference(*got.back(), move ? after : truth) <= 1e-6);
      // One transform per pose once both tools were seen.
      CHECK(r.node("tracking")->messages_out == (move ? 4u : 3u));
    }
}

TEST_CASE("the graph refuses a frame mismatch naming both frames", "[registration][nodes]") {
  const SimulatedSuite s = default_simulated_suite();
  const auto cal = write_suite_calibration(s, test::temp_dir("reg_nodes_mismatch"));
  {
    std::lock_guard lock(g_mutex);
    g_volumes = {suite_volume(s, "HFS")};
    g_poses = {make_pose(s.table_pose, "xray_table", 1), make_pose(s.carm_pose, "carm", 2)};
  }
  Executor ex(chain_graph(cal, /*swap=*/true));
  const RunResult r = ex.run();
  INFO(r.message);
  CHECK(r.status == RunStatus::Error);
  CHECK(r.failed_node == "chain");
  CHECK_THAT(r.message, Catch::Contains("frame mismatch") && Catch::Contains("'mr_table'") &&
                            Catch::Contains("'patient'"));
}

TEST_CASE("registration nodes report bad calibration files and params", "[registration][nodes]") {
  const auto dir = test::temp_dir("reg_nodes_bad");
  {
    std::ofstream(dir / "bad.json")
        << R"({"format": "cathflow-calibration", "version": 1, "date": "2026-12-13",
              "units": {"length": "mm"},
              "transforms": [{"from": "mr_table", "to": "xray_table", "translation": [0, 0]}]})";
  }
  Graph g;
  g.add_node("transfer", "registration.TableTransfer",
             json{{"calibration", (dir / "bad.json").string()}});
  g.add_node("sink", "core.Sink");
  g.add_link("transfer.transform", "sink.in");
  const RunResult r = run_graph(g);
  CHECK(r.status == RunStatus::Invalid);
  CHECK(r.failed_node == "transfer");
  CHECK_THAT(r.message, Catch::Contains("node 'transfer' (registration.TableTransfer)") &&
                            Catch::Contains("bad.json: /transforms/0/translation: expected an "
                                            "array of 3 numbers (mm)"));

  Graph g2;
  g2.add_node("carm", "registration.CArmProjection",
              json{{"source_to_image", 700.0}, {"source_to_isocentre", 800.0}});
  g2.add_node("sink", "core.Sink");
  g2.add_link("carm.projection", "sink.in");
  const RunResult r2 = run_graph(g2);
  CHECK(r2.status == RunStatus::Invalid);
  CHECK_THAT(r2.message, Catch::Contains("node 'carm'") && Catch::Contains("source_to_image_mm"));
}

TEST_CASE("PatientToTable uses the header's Patient Position and refuses unknown ones",
          "[registration][nodes]") {
  const SimulatedSuite s = default_simulated_suite();
  for (const char* pos : {"FFS", "XYZ", ""}) {
    {
      std::lock_guard lock(g_mutex);
      g_volumes = {suite_volume(s, pos)};
    }
    Graph g;
    g.add_node("mri", "test_registration.Volumes");
    g.add_node("position", "registration.PatientToTable", json{{"table_offset", {1, 2, 3}}});
    g.add_node("sink", "core.Sink", json{{"keep_payloads", 10}});
    g.add_link("mri.volume", "position.volume");
    g.add_link("position.transform", "sink.in");
    Executor ex(g);
    const RunResult r = ex.run();
    INFO(pos << ": " << r.message);
    if (std::string(pos) == "FFS") {
      REQUIRE(r.status == RunStatus::Ok);
      const auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
      REQUIRE(recs.size() == 1);
      const auto* t = static_cast<const Transform*>(recs[0].payload);
      CHECK(t->from == "patient");
      CHECK(t->to == "mr_table");
      CHECK(norm(t->apply({10, 20, 30}) - Vec3{-10 + 1, 20 + 2, -30 + 3}) < 1e-12);
    } else {
      CHECK(r.status == RunStatus::Error);
      CHECK_THAT(r.message, Catch::Contains("Patient Position (0018,5100)") &&
                                Catch::Contains("HFS, FFS, HFP"));
    }
  }
}

TEST_CASE("CArmProjection reads the real angiogram's tags", "[registration][nodes][shared-data]") {
  CATHFLOW_REQUIRE_SHARED_DATA(file, "xa/angio_0002.dcm");
  Graph g;
  g.add_node("carm", "registration.CArmProjection", json{{"dicom_file", file.string()}});
  g.add_node("sink", "core.Sink", json{{"keep_payloads", 10}});
  g.add_link("carm.projection", "sink.in");
  Executor ex(g);
  const RunResult r = ex.run();
  REQUIRE(r.status == RunStatus::Ok);
  const NodeReport* n = r.node("carm");
  CHECK(n->state == NodeState::Warning);  // the file lacks SID, SOD and pixel spacing
  CHECK_THAT(n->message, Catch::Contains("Distance Source to Detector (0018,1110) absent"));
  const auto got = projections(ex, "sink");
  REQUIRE(got.size() == 1);
  CHECK(got[0]->width == 512);
  WARN("registration.CArmProjection on angio_0002.dcm: " << describe(*got[0]));
  // The same projection as the math layer gives for RAO 32 / CRA 2 at the default distances.
  CArmGeometry g2;
  g2.primary_angle_deg = -32;
  g2.secondary_angle_deg = 2;
  g2.width = g2.height = 512;
  const Projection expect = carm_projection(g2);
  for (int i = 0; i < 12; ++i) CHECK(std::abs(got[0]->P[i] - expect.P[i]) < 1e-9);
}

TEST_CASE("FiducialCorrection recovers the documented example's motion", "[registration][nodes]") {
  const auto fid = test::source_dir() / "graphs" / "calibration" / "fiducials_example.json";
  Graph g;
  g.add_node("carm", "registration.CArmProjection");  // defaults: AP, SID 1200, SOD 800
  g.add_node("fix", "registration.FiducialCorrection", json{{"fiducials", fid.string()}});
  g.add_node("proj", "core.Sink", json{{"keep_payloads", 10}});
  g.add_node("corr", "core.Sink", json{{"keep_payloads", 10}});
  g.add_node("rms", "core.Sink");
  g.add_node("rms_mm", "core.Sink");
  g.add_link("carm.projection", "fix.projection");
  g.add_link("fix.projection", "proj.in");
  g.add_link("fix.correction", "corr.in");
  g.add_link("fix.rms_px", "rms.in");
  g.add_link("fix.rms_mm", "rms_mm.in");
  Executor ex(g);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const auto corr = dynamic_cast<SinkNode*>(ex.node("corr"))->records();
  REQUIRE(corr.size() == 1);
  const auto* t = static_cast<const Transform*>(corr[0].payload);
  // The picks correspond to a 2.0 mm move to the left and 1.5 mm toward the feet (pixels rounded
  // to 0.001 px in the file).
  const Vec3 shift = t->apply({0, 0, 0});
  INFO("recovered shift " << shift.x << ", " << shift.y << ", " << shift.z);
  CHECK(norm(shift - Vec3{2.0, 0, -1.5}) < 0.05);
  CHECK(rotation_angle_rad(t->matrix) * kRadToDeg < 0.05);
  const auto rms = dynamic_cast<SinkNode*>(ex.node("rms"))->records();
  REQUIRE(rms.size() == 1);
  CHECK(std::stod(rms[0].value) < 0.01);
  CHECK_THAT(r.node("fix")->message, Catch::Contains("6 fiducials"));
  CHECK(r.node("fix")->state == NodeState::Done);

  // The same correction against a 1 mm limit: a warning on the node.
  Graph g1 = g;
  g1.set_param("fix", "max_correction_mm", 1.0);
  const RunResult r1 = run_graph(g1);
  REQUIRE(r1.status == RunStatus::Ok);
  CHECK(r1.node("fix")->state == NodeState::Warning);
  CHECK_THAT(r1.node("fix")->message, Catch::Contains("the fiducial correction is large (2.50 mm"));

  // Fiducials in another frame than the projection: refused naming both.
  Graph g2;
  g2.add_node("carm", "registration.CArmProjection", json{{"frame", "patient"}});
  g2.add_node("fix", "registration.FiducialCorrection", json{{"fiducials", fid.string()}});
  g2.add_node("sink", "core.Sink");
  g2.add_link("carm.projection", "fix.projection");
  g2.add_link("fix.projection", "sink.in");
  const RunResult r2 = run_graph(g2);
  CHECK(r2.status == RunStatus::Error);
  CHECK_THAT(r2.message, Catch::Contains("frames 'carm'") || Catch::Contains("frame 'carm'"));
  CHECK_THAT(r2.message, Catch::Contains("'patient'"));
}

TEST_CASE("TrackedPose skips poses the tracker lost and checks the tracker frame",
          "[registration][nodes]") {
  const SimulatedSuite s = default_simulated_suite();
  const auto cal = write_suite_calibration(s, test::temp_dir("reg_nodes_tracking"));
  Pose lost = make_pose(s.carm_pose, "carm", 3'000'000);
  lost.valid = false;
  Pose other_tracker = make_pose(s.carm_pose, "carm", 4'000'000);
  {
    std::lock_guard lock(g_mutex);
    g_poses = {make_pose(s.table_pose, "xray_table", 1'000'000),
               make_pose(s.carm_pose, "carm", 2'000'000), lost,
               make_pose(s.carm_pose, "needle", 3'500'000)};
  }
  Graph g;
  g.add_node("poses", "test_registration.Poses");
  g.add_node("tracking", "registration.TrackedPose", json{{"calibration", cal.string()}});
  g.add_node("sink", "core.Sink", json{{"keep_payloads", 10}});
  g.add_link("poses.pose", "tracking.pose");
  g.add_link("tracking.transform", "sink.in");
  Executor ex(g);
  const RunResult r = ex.run();
  REQUIRE(r.status == RunStatus::Ok);
  const auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
  REQUIRE(recs.size() == 1);  // the lost pose and the unknown tool emit nothing
  CHECK(recs[0].timestamp_ns == 2'000'000);
  const auto* t = static_cast<const Transform*>(recs[0].payload);
  CHECK(t->from == "xray_table");
  CHECK(t->to == "carm");
  CHECK(max_abs_diff(t->matrix, suite_xray_table_to_carm(s, s.table_pose, s.carm_pose).matrix) <
        1e-9);
  CHECK(r.node("tracking")->state == NodeState::Warning);

  other_tracker.transform.to = "tracker_2";
  {
    std::lock_guard lock(g_mutex);
    g_poses = {make_pose(s.table_pose, "xray_table", 1), other_tracker};
  }
  const RunResult r2 = run_graph(g);
  CHECK(r2.status == RunStatus::Error);
  CHECK_THAT(r2.message, Catch::Contains("'tracker'") && Catch::Contains("'tracker_2'"));
}

TEST_CASE("Compose reports a chain that never completes", "[registration][nodes]") {
  const SimulatedSuite s = default_simulated_suite();
  {
    std::lock_guard lock(g_mutex);
    g_volumes = {suite_volume(s, "HFS")};
  }
  // No transform at all: the projection alone is not emitted (it would be in the wrong frame).
  Graph g;
  g.add_node("carm", "registration.CArmProjection");
  g.add_node("chain", "registration.Compose");
  g.add_node("sink", "core.Sink");
  g.add_link("carm.projection", "chain.projection");
  g.add_link("chain.projection", "sink.in");
  RunResult r = run_graph(g);
  CHECK(r.status == RunStatus::Error);
  CHECK(r.failed_node == "chain");
  CHECK_THAT(r.message, Catch::Contains("never emitted a projection: no transform input"));

  // links = 2 but only t1 connected: waits for t2, and says so at the end.
  Graph g2 = g;
  g2.set_param("chain", "links", 2);
  g2.add_node("mri", "test_registration.Volumes");
  g2.add_node("image", "registration.DicomToPatient");
  g2.add_link("mri.volume", "image.volume");
  g2.add_link("image.transform", "chain.t1");
  r = run_graph(g2);
  CHECK(r.status == RunStatus::Error);
  CHECK_THAT(r.message, Catch::Contains("waiting for input t2 (param links is 2)"));

  // Auto: t1 alone ends at 'patient', the projection starts at 'carm': a frame error at the end.
  Graph g3 = g2;
  g3.set_param("chain", "links", 0);
  r = run_graph(g3);
  CHECK(r.status == RunStatus::Error);
  CHECK_THAT(r.message,
             Catch::Contains("ends at frame 'patient'") && Catch::Contains("starts from 'carm'"));
}
