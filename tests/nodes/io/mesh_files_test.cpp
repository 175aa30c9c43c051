// Tests of mesh files and mesh-series folders (nodes/io/mesh_files.hpp): every format round-trips
// an exact closed surface, writes are atomic, series.json is complete, bad input gives clear
// errors.
#include "nodes/io/mesh_files.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::io;
namespace fs = std::filesystem;

namespace {

// A closed, outward-oriented octahedron-subdivided sphere of radius r around c.
Mesh sphere(double r, Vec3 c, int levels = 3) {
  Mesh m;
  m.vertices = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                 {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int l = 0; l < levels; ++l) {
    std::vector<std::array<std::uint32_t, 3>> next;
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.vertices.push_back(normalized((m.vertices[a] + m.vertices[b]) * 0.5));
      return mid[key] = static_cast<std::uint32_t>(m.vertices.size() - 1);
    };
    for (const auto& t : m.triangles) {
      const auto a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), cc = midpoint(t[2], t[0]);
      next.push_back({t[0], a, cc});
      next.push_back({t[1], b, a});
      next.push_back({t[2], cc, b});
      next.push_back({a, b, cc});
    }
    m.triangles = next;
  }
  for (auto& v : m.vertices) v = c + v * r;
  return m;
}

}  // namespace

TEST_CASE("mesh files round-trip in every format", "[mesh]") {
  const fs::path dir = test::temp_dir("mesh_formats");
  Mesh m = sphere(20, {12.5, -30.25, 101.125});
  m.phase_index = 3;
  m.phase_count = 20;
  m.trigger_time_ms = 128.5;
  const double vol = enclosed_volume_mm3(m);
  CHECK(vol > 0);
  for (const char* ext : {"ply", "obj", "stl", "off", "vtk"})
    for (bool binary : {true, false}) {
      const fs::path f = dir / (std::string(binary ? "b_" : "a_") + "sphere." + ext);
      INFO(f);
      write_mesh(f, m, binary);
      REQUIRE(fs::exists(f));
      const Mesh r = read_mesh(f);
      CHECK(r.triangles.size() == m.triangles.size());
      const double tol = std::string(ext) == "stl" ? 1e-4 : 1e-9;  // STL stores floats
      CHECK(enclosed_volume_mm3(r) == Approx(vol).epsilon(tol));
      CHECK(surface_area_mm2(r) == Approx(surface_area_mm2(m)).epsilon(tol));
      if (std::string(ext) != "stl") {  // indexed formats keep vertices and their order
        REQUIRE(r.vertices.size() == m.vertices.size());
        double worst = 0;
        for (std::size_t i = 0; i < m.vertices.size(); ++i)
          worst = std::max(worst, norm(r.vertices[i] - m.vertices[i]));
        CHECK(worst < 1e-9);
        CHECK(r.triangles == m.triangles);
      }
      if (std::string(ext) == "vtk") {
        CHECK(r.phase_index == 3);
        CHECK(r.trigger_time_ms == Approx(128.5));
      }
    }
  // No temporary files are left beside the outputs.
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().filename().string()[0] != '.');
}

TEST_CASE("mesh files: bad input gives clear errors", "[mesh]") {
  const fs::path dir = test::temp_dir("mesh_errors");
  Mesh m = sphere(5, {0, 0, 0}, 1);
  CHECK_THROWS_WITH(write_mesh(dir / "x.xyz", m),
                    Catch::Contains("x.xyz") && Catch::Contains("unknown extension"));
  Mesh broken = m;
  broken.triangles.push_back({0, 1, 9999});
  CHECK_THROWS_WITH(write_mesh(dir / "b.ply", broken),
                    Catch::Contains("b.ply") && Catch::Contains("vertex 9999"));
  CHECK(!fs::exists(dir / "b.ply"));
  CHECK_THROWS_WITH(read_mesh(dir / "none.off"),
                    Catch::Contains("none.off") && Catch::Contains("does not exist"));
  std::ofstream(dir / "bad.vtk")
      << "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 double\n0 0 0\n1 0 0\n";
  CHECK_THROWS_WITH(read_mesh(dir / "bad.vtk"),
                    Catch::Contains("bad.vtk") && Catch::Contains("truncated"));
  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  CHECK_THROWS_WITH(read_mesh(dir / "bad.off"), Catch::Contains("bad.off"));
}

TEST_CASE("mesh series folder: series.json, atomic replace, read back", "[mesh]") {
  const fs::path dir = test::temp_dir("mesh_series");
  MeshSeries s;
  s.nominal_interval_ms = 857.0;
  for (int p = 0; p < 4; ++p) {
    auto m = std::make_shared<Mesh>(sphere(10 + p, {0, 0, 0}, 2));
    m->phase_index = p;
    m->phase_count = 4;
    m->trigger_time_ms = p * 200.0;
    s.trigger_times_ms.push_back(p * 200.0);
    s.phases.push_back(m);
  }
  for (const char* fmt : {"ply", "vtk", "obj"}) {
    const fs::path folder = dir / fmt;
    write_mesh_series(folder, s, mesh_format_from_string(fmt));
    const auto j = nlohmann::json::parse(test::read_text(folder / "series.json"));
    CHECK(j["format"] == "cathflow-mesh-series");
    REQUIRE(j["phases"].size() == 4);
    CHECK(j["phases"][2]["file"] == std::string("phase_02.") + fmt);
    CHECK(j["phases"][2]["trigger_time_ms"] == 400.0);
    CHECK(j["phases"][2]["triangles"] == s.phases[2]->triangles.size());
    CHECK(j["phases"][2]["volume_ml"].get<double>() ==
          Approx(enclosed_volume_mm3(*s.phases[2]) / 1000));
    const MeshSeries r = read_mesh_series(folder);
    REQUIRE(r.phases.size() == 4);
    CHECK(r.trigger_times_ms == s.trigger_times_ms);
    CHECK(r.nominal_interval_ms == 857.0);
    CHECK(r.phases[3]->phase_index == 3);
    CHECK(enclosed_volume_mm3(*r.phases[1]) == Approx(enclosed_volume_mm3(*s.phases[1])));
  }
  // Replacing an existing series is atomic; a failed write keeps the old one intact.
  MeshSeries bad = s;
  auto broken = std::make_shared<Mesh>(*s.phases[0]);
  broken->triangles.push_back({0, 0, 123456});
  bad.phases[3] = broken;
  CHECK_THROWS_WITH(write_mesh_series(dir / "ply", bad, MeshFormat::Ply),
                    Catch::Contains("vertex 123456"));
  CHECK(read_mesh_series(dir / "ply").phases.size() == 4);
  int temps = 0;
  for (const auto& e : fs::directory_iterator(dir)) temps += e.path().filename().string()[0] == '.';
  CHECK(temps == 0);
  // A series.json that disagrees with its files is refused, naming both.
  auto j = nlohmann::json::parse(test::read_text(dir / "vtk" / "series.json"));
  j["phases"][1]["triangles"] = 3;
  std::ofstream(dir / "vtk" / "series.json") << j.dump();
  CHECK_THROWS_WITH(read_mesh_series(dir / "vtk"),
                    Catch::Contains("series.json") && Catch::Contains("phase_01.vtk"));
  CHECK_THROWS_WITH(read_mesh_series(dir / "nothing"), Catch::Contains("missing series.json"));
}

TEST_CASE("mesh files open in VTK's readers (those ParaView and 3D Slicer use)", "[mesh][vtk]") {
  const auto probe = test::run_command("/usr/bin/python3 -c 'import vtk' 2>&1");
  if (probe.exit_code != 0) {
    WARN("skipped: Debian's python3-vtk9 is not installed (" << probe.output << ")");
    return;
  }
  const fs::path dir = test::temp_dir("mesh_vtk_readers");
  const Mesh m = sphere(15, {3, -4, 50}, 3);
  const double vol = enclosed_volume_mm3(m);
  for (const char* ext : {"ply", "obj", "stl", "vtk"})
    for (bool binary : {true, false})
      write_mesh(dir / (std::string(binary ? "b." : "a.") + ext), m, binary);
  std::ofstream(dir / "check.py") << R"(import sys, vtk
readers = {'ply': vtk.vtkPLYReader, 'obj': vtk.vtkOBJReader, 'stl': vtk.vtkSTLReader, 'vtk': vtk.vtkPolyDataReader}
for f in sys.argv[1:]:
    r = readers[f.rsplit('.', 1)[1]]()
    r.SetFileName(f)
    r.Update()
    pd = r.GetOutput()
    tri = vtk.vtkTriangleFilter()
    tri.SetInputData(pd)
    mp = vtk.vtkMassProperties()
    mp.SetInputConnection(tri.GetOutputPort())
    mp.Update()
    print(f.rsplit('/', 1)[1], pd.GetNumberOfPolys(), '%.6f' % mp.GetVolume())
)";
  std::string args;
  for (const char* n : {"a.ply", "b.ply", "a.obj", "b.obj", "a.stl", "b.stl", "a.vtk", "b.vtk"})
    args += " " + test::shell_quote((dir / n).string());
  const auto r = test::run_command("/usr/bin/python3 " +
                                   test::shell_quote((dir / "check.py").string()) + args);
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  std::istringstream lines(r.output);
  std::string name;
  std::size_t polys = 0;
  double v = 0;
  int seen = 0;
  while (lines >> name >> polys >> v) {
    INFO(name);
    CHECK(polys == m.triangles.size());
    CHECK(v == Approx(vol).epsilon(1e-4));
    ++seen;
  }
  CHECK(seen == 8);
}
