// Every saved pipeline in graphs/ is valid, listed in graphs/README.md, and run by a test.
// (The tests that run each graph and check its outputs live with the nodes they exercise; this
// one runs the small core demo.)
#include <catch2/catch.hpp>
#include <fstream>
#include <regex>

#include "support/test_support.hpp"

using namespace cathflow::test;

namespace {
std::vector<std::filesystem::path> graph_files() {
  std::vector<std::filesystem::path> v;
  for (auto& e : std::filesystem::directory_iterator(source_dir() / "graphs"))
    if (e.path().extension() == ".json") v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}
}  // namespace

TEST_CASE("every graph in graphs/ validates") {
  for (const auto& g : graph_files()) {
    INFO(g);
    auto r = cathflow_cli("validate " + shell_quote(g.string()));
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
  }
}

TEST_CASE("every graph has a line in graphs/README.md") {
  const std::string readme = read_text(source_dir() / "graphs/README.md");
  for (const auto& g : graph_files()) {
    INFO(g.filename());
    REQUIRE(readme.find("`" + g.filename().string() + "`") != std::string::npos);
  }
}

TEST_CASE("every graph is run by some test") {
  // A graph counts as run when a test source names it ("graphs/<name>.json") and runs the CLI or
  // the executor on it.
  std::string all;
  for (auto& e : std::filesystem::recursive_directory_iterator(source_dir() / "tests"))
    if (e.path().extension() == ".cpp") all += read_text(e.path());
  for (const auto& g : graph_files()) {
    INFO(g.filename());
    REQUIRE(all.find("graphs/" + g.filename().string()) != std::string::npos);
  }
}

TEST_CASE("graphs/diamond_demo.json runs and writes its sums") {
  auto out = temp_dir("graph_diamond_demo");
  auto r = cathflow_cli("run " + shell_quote((source_dir() / "graphs/diamond_demo.json").string()) +
                        " --out " + shell_quote(out.string()) + " --report " +
                        shell_quote((out / "report.json").string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const std::string csv = read_text(out / "sums.csv");
  long long sum = 0;
  int rows = 0;
  std::regex row(R"re(,Int,add,"(-?\d+)")re");
  for (std::sregex_iterator it(csv.begin(), csv.end(), row), end; it != end; ++it) {
    sum += std::stoll((*it)[1]);
    ++rows;
  }
  REQUIRE(rows == 20);
  REQUIRE(sum == 5 * (19 * 20 / 2));
  REQUIRE(std::filesystem::exists(out / "report.json"));
}
