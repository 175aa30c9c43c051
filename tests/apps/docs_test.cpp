// docs/nodes.md is generated from the node declarations: it must equal what
// `cathflow list-nodes --markdown` prints now, so the reference cannot drift.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <set>

#include "support/test_support.hpp"

using namespace cathflow;

TEST_CASE("docs/nodes.md equals the generated node reference") {
  const auto r = test::cathflow_cli("list-nodes --markdown");
  REQUIRE(r.exit_code == 0);
  const std::string expected = test::read_text(test::source_dir() / "docs" / "nodes.md");
  // A build with a subset of node folders lists fewer types: compare only a full build.
  for (const char* cat : {"## io", "## segmentation", "## meshing", "## registration", "## devices",
                          "## render", "## report"})
    if (r.output.find(std::string("\n") + cat + "\n") == std::string::npos) {
      WARN("skipped: this build lacks the node folder of '" << cat << "'");
      return;
    }
  INFO("docs/nodes.md is out of date: run scripts/gen-docs.sh and commit docs/nodes.md");
  REQUIRE(r.output == expected);
}

TEST_CASE("every node type, port and param in the reference has a doc") {
  const auto r = test::cathflow_cli("list-nodes --json");
  REQUIRE(r.exit_code == 0);
  const auto arr = nlohmann::json::parse(r.output);
  REQUIRE(arr.size() > 10);
  for (const auto& d : arr) {
    INFO(d["type"].get<std::string>());
    REQUIRE_FALSE(d["doc"].get<std::string>().empty());
    for (const char* k : {"inputs", "outputs", "params"})
      for (const auto& x : d[k]) {
        INFO(k << " " << x["name"].get<std::string>());
        REQUIRE_FALSE(x["doc"].get<std::string>().empty());
      }
  }
}
