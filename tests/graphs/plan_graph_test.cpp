// tests/graphs/plan_graph_test.cpp — graphs/plan.json, the planning step of a real procedure:
// on each Sunnybrook study with no setting but mri.path, and on the built-in phantom (patient
// realism), it writes one closed mesh per phase with the DICOM's trigger times and RR interval,
// the segmentation, and a report whose figures come from the patient (no phantom numbers).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

using namespace cathflow::test;
using nlohmann::json;

namespace {

json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  REQUIRE(in.good());
  return json::parse(in);
}

void check_plan_outputs(const std::filesystem::path& out, int phases) {
  REQUIRE(std::filesystem::exists(out / "report.html"));
  REQUIRE(std::filesystem::exists(out / "segmentation.nii.gz"));
  REQUIRE(std::filesystem::exists(out / "lv_seed.png"));
  const json series = read_json(out / "meshes" / "series.json");
  REQUIRE(series["phases"].size() == static_cast<std::size_t>(phases));
  CHECK(series["nominal_interval_ms"].get<double>() > 300);
  for (const auto& p : series["phases"])
    CHECK(std::filesystem::exists(out / "meshes" / p["file"].get<std::string>()));
  const json rep = read_json(out / "report.json");
  REQUIRE(rep["volumes"].size() == static_cast<std::size_t>(phases));
  double prev_t = -1;
  for (const auto& v : rep["volumes"]) {
    CHECK(v["volume_ml"].get<double>() > 20);
    CHECK(v["trigger_time_ms"].get<double>() > prev_t);
    prev_t = v["trigger_time_ms"].get<double>();
  }
  const int ed = rep["ed_phase"].get<int>(), es = rep["es_phase"].get<int>();
  CHECK(ed != es);
  const double edv = rep["ejection_fraction"]["edv_ml"].get<double>();
  const double esv = rep["ejection_fraction"]["esv_ml"].get<double>();
  CHECK(edv == Approx(rep["volumes"][static_cast<std::size_t>(ed)]["volume_ml"].get<double>()));
  CHECK(rep["ejection_fraction"]["ef_percent"].get<double>() == Approx(100 * (edv - esv) / edv));
  CHECK(rep["warnings"].is_array());
  for (const auto& m : rep["meshes"]) CHECK(m["closed"].get<bool>());
}

}  // namespace

TEST_CASE("graphs/plan.json on Sunnybrook studies, with only mri.path set", "[plan][real]") {
  CATHFLOW_REQUIRE_SHARED_DATA(root, "dicom/sunnybrook");
  for (const char* study : {"SCD0000101", "SCD0000201"}) {
    INFO(study);
    const auto out = temp_dir(std::string("plan_") + study);
    const auto r =
        cathflow_cli("run " + shell_quote((source_dir() / "graphs/plan.json").string()) +
                     " --set mri.path=" + shell_quote((root / study / "dicom").string()) +
                     " --out " + shell_quote(out.string()));
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
    CHECK(r.output.find("node 'lv': LV seed (auto)") != std::string::npos);
    check_plan_outputs(out, 20);
    const json rep = read_json(out / "report.json");
    // The header is the patient's, exactly as the DICOM has it; no truth anywhere.
    CHECK(rep["patient"]["source"] == "DICOM");
    CHECK(rep["patient"]["name"] == study);
    CHECK(rep["patient"]["id"] == study);
    CHECK(rep["volumes"][0].contains("truth_ml") == false);
    CHECK(rep.contains("truth_ejection_fraction") == false);
    const std::string html = read_text(out / "report.html");
    CHECK(html.find(study) != std::string::npos);
    CHECK(html.find("truth") == std::string::npos);
    CHECK(html.find("phantom") == std::string::npos);
    // The RR interval is the DICOM's, carried to the meshes.
    const json series = read_json(out / "meshes" / "series.json");
    CHECK(series["nominal_interval_ms"].get<double>() > 600);
  }
}

TEST_CASE("graphs/plan.json on the built-in phantom: the same graph, with truth", "[plan]") {
  const auto out = temp_dir("plan_phantom");
  const auto r = cathflow_cli("run " + shell_quote((source_dir() / "graphs/plan.json").string()) +
                              " --set mri.phases=8 --out " + shell_quote(out.string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  check_plan_outputs(out, 8);
  const json rep = read_json(out / "report.json");
  CHECK(rep["patient"]["source"] == "phantom");
  CHECK(rep["volumes"][0].contains("truth_ml"));
  CHECK(rep.contains("truth_ejection_fraction"));
}
