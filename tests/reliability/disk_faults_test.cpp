// tests/reliability/disk_faults_test.cpp — a full disk or an unwritable output folder while
// writing meshes or a recording. The disk-full case is made portable (no root mount) with
// RLIMIT_FSIZE on the CLI child: every write past the limit fails with EFBIG, as ENOSPC would.
// Each test checks: exit code 3 (or 2 when nothing could run), a message naming the node and the
// file, earlier outputs byte-identical, and no temporary or half-written file under a final name.
#include <unistd.h>

#include <catch2/catch.hpp>

#include "core/graph/graph_io.hpp"
#include "nodes/io/session.hpp"
#include "reliability/reliability_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;

namespace {
bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// A small phantom (3 phases) -> threshold -> marching cubes -> series -> PLY files in <out>/meshes.
fs::path write_mesh_graph(const fs::path& dir) {
  const fs::path g = dir / "meshes.json";
  write_file_atomic(g, R"({
  "format": "cathflow-graph",
  "version": 1,
  "nodes": [
    {"id": "phantom", "type": "io.Phantom", "params": {"contrast": "enhanced", "phases": 3, "slices": 10, "matrix": 48, "spacing": [3.0, 3.0, 8.0], "write_truth": false}},
    {"id": "threshold", "type": "segmentation.Threshold", "params": {"method": "fixed", "level": 560}},
    {"id": "surface", "type": "meshing.MarchingCubes", "params": {"field": "auto", "sigma": 0.0}},
    {"id": "series", "type": "meshing.CollectSeries", "params": {}},
    {"id": "writer", "type": "io.MeshSeriesWriter", "params": {"folder": "meshes", "format": "ply"}}
  ],
  "links": [
    {"from": "phantom.volume", "to": "threshold.volume"},
    {"from": "threshold.labels", "to": "surface.labels"},
    {"from": "phantom.volume", "to": "surface.image"},
    {"from": "surface.mesh", "to": "series.meshes"},
    {"from": "series.series", "to": "writer.series"}
  ]
}
)");
  return g;
}

// 20000 integers recorded to <session>/ints.cfstream, each record handed to the OS at once.
fs::path write_record_graph(const fs::path& dir, const fs::path& session) {
  const fs::path g = dir / "record.json";
  json j = json::parse(R"({
  "format": "cathflow-graph",
  "version": 1,
  "nodes": [
    {"id": "count", "type": "core.Counter", "params": {"count": 20000, "batch": 64}},
    {"id": "rec", "type": "io.Recorder", "params": {"stream": "ints", "flush": "write", "index_interval_s": 0.0}}
  ],
  "links": [{"from": "count.out", "to": "rec.in"}]
})");
  j["nodes"][1]["params"]["session"] = session.string();
  write_file_atomic(g, j.dump(2) + "\n");
  return g;
}
}  // namespace

TEST_CASE("Disk full while writing a mesh series: clear error, earlier series intact",
          "[reliability][disk]") {
  const fs::path dir = temp_dir("reliability_disk_meshes");
  const fs::path g = write_mesh_graph(dir);
  const fs::path out = dir / "out";
  const ChildResult first = run_cli({"run", g.string(), "--out", out.string()});
  INFO(first.output);
  REQUIRE(first.exit_code == 0);
  const auto before = snapshot(out);
  REQUIRE(before.count("meshes/phase_00.ply") == 1);
  REQUIRE(before.count("meshes/series.json") == 1);
  REQUIRE(before.at("meshes/phase_00.ply").size() > 16384);

  // Second run: no file may grow past 16 KiB, so the first PLY of the new series fails.
  const ChildResult full = run_cli({"run", g.string(), "--out", out.string()}, 16384);
  INFO(full.output);
  CHECK(full.exit_code == 3);
  CHECK(contains(full.output, "node 'writer' failed"));
  CHECK(contains(full.output, "cannot write mesh"));
  CHECK(contains(full.output, "phase_00.ply"));
  CHECK(contains(full.output, "File too large"));  // the system's reason, not just "failed"
  CHECK(snapshot(out) == before);                  // the earlier series, byte for byte
  CHECK(temporaries(dir).empty());
}

TEST_CASE("Unwritable output folder: clear error naming it, nothing written",
          "[reliability][disk]") {
  const fs::path dir = temp_dir("reliability_unwritable");
  const fs::path g = write_mesh_graph(dir);
  // A regular file where the output folder's parent should be: no process (root included) can
  // create the folder, so the case does not depend on permissions.
  write_file_atomic(dir / "not_a_folder", "x");
  const fs::path out = dir / "not_a_folder" / "out";
  const ChildResult r = run_cli({"run", g.string(), "--out", out.string()});
  INFO(r.output);
  CHECK((r.exit_code == 2 || r.exit_code == 3));
  CHECK(contains(r.output, "not_a_folder"));
  CHECK(read_text(dir / "not_a_folder") == "x");
  CHECK(temporaries(dir).empty());

  if (::geteuid() != 0) {  // permission bits bind only non-root users
    const fs::path ro = dir / "read_only";
    fs::create_directories(ro);
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    const ChildResult p = run_cli({"run", g.string(), "--out", (ro / "out").string()});
    fs::permissions(ro, fs::perms::owner_all);
    INFO(p.output);
    CHECK((p.exit_code == 2 || p.exit_code == 3));
    CHECK(contains(p.output, "read_only"));
    CHECK(fs::is_empty(ro));
  }
}

TEST_CASE("Disk full while recording: clear error, the records written so far stay readable",
          "[reliability][disk]") {
  const fs::path dir = temp_dir("reliability_disk_recording");
  const fs::path session = dir / "session";
  const fs::path g = write_record_graph(dir, session);
  // 20000 records of ~70 bytes need ~1.4 MB; the stream may not grow past 64 KiB.
  const ChildResult r = run_cli({"run", g.string()}, 65536);
  INFO(r.output);
  CHECK(r.exit_code == 3);
  CHECK(contains(r.output, "node 'rec' failed"));
  CHECK(contains(r.output, "ints.cfstream"));
  CHECK(contains(r.output, "File too large"));
  REQUIRE(fs::exists(session / "ints.cfstream"));
  CHECK(fs::file_size(session / "ints.cfstream") <= 65536);
  // Every record that reached the file is whole and in order; a torn last record (a short
  // write at the limit) is the only damage allowed, and reopening for append recovers it.
  std::uint64_t expect_seq = 0;
  bool in_order = true;
  const io::ScanResult s = io::scan_stream_file(session / "ints.cfstream",
                                                [&](const io::StreamRecord& rec, std::uint64_t) {
                                                  in_order = in_order && rec.seq == expect_seq;
                                                  ++expect_seq;
                                                });
  CHECK(s.header_ok);
  CHECK(s.records > 500);
  CHECK(s.corrupt == 0);
  CHECK(in_order);
  // The index is valid JSON describing the stream (rebuilt from the file when it lags behind).
  const io::SessionIndex idx = io::load_session_index(session);
  REQUIRE(idx.streams.count("ints") == 1);
  CHECK(idx.streams.at("ints").records == s.records);
  CHECK(temporaries(dir).empty());
}
