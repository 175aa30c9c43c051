// `cathflow dicom-info` on a real cine stack suggests an LV seed (segmentation::locate_lv on the
// decoded phases) inside the series' bounds, in its text and its --json.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "core/graph/node.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

TEST_CASE("dicom-info suggests an LV seed for a cine stack (Sunnybrook SCD0000101)",
          "[cli][dicom][shared]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/sunnybrook/SCD0000101/dicom");
  if (!NodeRegistry::instance().find("segmentation.LvCavity")) {
    WARN("skipped: this build has no nodes/segmentation (CATHFLOW_NODE_FOLDERS)");
    return;
  }
  auto r = test::cathflow_cli("dicom-info " + test::shell_quote(dir.string()) + " --json");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.output);
  const auto& s = j["series"].at(0);
  REQUIRE(s["lv_seed"].is_object());
  const auto& seed = s["lv_seed"];
  CHECK(seed["slice"].get<int>() >= 0);
  CHECK(seed["slice"].get<int>() < 12);
  CHECK(seed["method"] == "auto");
  for (int a = 0; a < 3; ++a) {
    CHECK(seed["patient_mm"][a].get<double>() >= s["bounds_mm"]["min"][a].get<double>());
    CHECK(seed["patient_mm"][a].get<double>() <= s["bounds_mm"]["max"][a].get<double>());
  }
  CHECK(seed["pixel"][0].get<double>() >= 0);
  CHECK(seed["pixel"][1].get<double>() < 256);
  const auto t = test::cathflow_cli("dicom-info " + test::shell_quote(dir.string()));
  CHECK_THAT(t.output, Catch::Contains("LV seed      (") && Catch::Contains("--set lv.seed="));
  const auto none =
      test::cathflow_cli("dicom-info " + test::shell_quote(dir.string()) + " --no-seed --json");
  CHECK(!nlohmann::json::parse(none.output)["series"][0].contains("lv_seed"));
}
