// Validation: every kind of problem is found, all at once, each naming where, what was expected
// and what was found. (The file corpus in bad_graphs/ is checked through the CLI in cli_test.)
#include <catch2/catch.hpp>

#include "core/graph/graph.hpp"
#include "core/graph/graph_io.hpp"

using namespace cathflow;

namespace {
std::vector<std::string> problems_of(const std::string& text) {
  auto r = graph_from_json_text(text, "g.json");
  auto more = r.graph.validate();
  r.problems.insert(r.problems.end(), more.begin(), more.end());
  std::vector<std::string> v;
  for (auto& p : r.problems) v.push_back(p.str());
  return v;
}
bool has(const std::vector<std::string>& v, const std::string& frag) {
  for (auto& s : v)
    if (s.find(frag) != std::string::npos) return true;
  return false;
}
std::string head = R"({"format": "cathflow-graph", "version": 1, )";
}  // namespace

TEST_CASE("a valid graph has no problems") {
  auto v =
      problems_of(head + R"("nodes": [{"id": "a", "type": "core.Counter", "params": {"count": 3}},
    {"id": "s", "type": "core.Sink"}], "links": [{"from": "a.out", "to": "s.in"}]})");
  INFO(v.size());
  REQUIRE(v.empty());
}

TEST_CASE("unknown node type suggests the closest names") {
  auto v = problems_of(head + R"("nodes": [{"id": "a", "type": "core.Sinc"}], "links": []})");
  REQUIRE(has(v,
              "g.json: /nodes/0/type: node 'a': unknown node type 'core.Sinc'; closest known "
              "types: core.Sink"));
}

TEST_CASE("unknown ports list the valid ones") {
  auto v = problems_of(
      head + R"("nodes": [{"id": "a", "type": "core.Counter"}, {"id": "x", "type": "core.Add"},
    {"id": "s", "type": "core.Sink"}], "links": [{"from": "a.out", "to": "x.c"}, {"from": "a.value", "to": "s.in"}]})");
  REQUIRE(has(v, "/links/0/to: node 'x' has no input 'c'; inputs are: a, b"));
  REQUIRE(has(v, "/links/1/from: node 'a' has no output 'value'; outputs are: out"));
}

TEST_CASE("type mismatch names both types") {
  auto v = problems_of(
      head + R"("nodes": [{"id": "c", "type": "core.Constant"}, {"id": "x", "type": "core.Scale"}],
    "links": [{"from": "c.out", "to": "x.in"}]})");
  REQUIRE(has(v, "type mismatch: output 'c.out' is Float, input 'x.in' expects Int"));
}

TEST_CASE("duplicate ids, second links, cycles and unconnected inputs") {
  auto v = problems_of(
      head + R"("nodes": [{"id": "a", "type": "core.Counter"}, {"id": "a", "type": "core.Counter"},
    {"id": "x", "type": "core.Add"}, {"id": "y", "type": "core.Scale"}, {"id": "z", "type": "core.Scale"}],
    "links": [{"from": "a.out", "to": "x.a"}, {"from": "x.sum", "to": "y.in"}, {"from": "y.out", "to": "x.b"},
              {"from": "a.out", "to": "y.in"}]})");
  REQUIRE(has(v, "/nodes/1/id: duplicate node id 'a' (first defined at /nodes/0)"));
  REQUIRE(
      has(v, "input 'y.in' already has a link from 'x.sum' (/links/1); an input takes one link"));
  REQUIRE(has(v, "cycle: x -> y -> x"));
  REQUIRE(has(v, "node 'z' (core.Scale): required input 'in' (Int) is not connected"));
}

TEST_CASE("param problems: wrong JSON type, range, enum, vec3, unknown") {
  auto v = problems_of(head + R"("nodes": [
    {"id": "m", "type": "test.Modes", "params": {"mode": "otsuu", "seed_point": [1, "2", 3], "level": 1.5, "levle": 1}},
    {"id": "c", "type": "core.Counter", "params": {"count": "ten", "start": 1.5}},
    {"id": "s", "type": "core.Sink", "params": {"write": "yes"}}], "links": [{"from": "c.out", "to": "s.in"}]})");
  REQUIRE(has(
      v,
      "/nodes/0/params/mode: node 'm' param 'mode': expected one of fixed, otsu, found \"otsuu\""));
  REQUIRE(has(
      v,
      "/nodes/0/params/seed_point: node 'm' param 'seed_point': expected an array of 3 numbers"));
  REQUIRE(has(
      v, "/nodes/0/params/level: node 'm' param 'level': expected a value in [0, 1], found 1.5"));
  REQUIRE(has(v,
              "/nodes/0/params/levle: node 'm' (test.Modes) has no param 'levle'; params are: "
              "mode, seed_point, level"));
  REQUIRE(has(v,
              "/nodes/1/params/count: node 'c' param 'count': expected an integer, found a string "
              "\"ten\""));
  REQUIRE(has(
      v, "/nodes/1/params/start: node 'c' param 'start': expected an integer, found a number 1.5"));
  REQUIRE(has(v,
              "/nodes/2/params/write: node 's' param 'write': expected a boolean (true or false), "
              "found a string"));
  REQUIRE(v.size() == 7);
}

TEST_CASE("newer format versions are refused") {
  auto v = problems_of(R"({"format": "cathflow-graph", "version": 2, "nodes": []})");
  REQUIRE(has(v, "g.json: /version: format version 2 is newer than this cathflow supports (1)"));
}

TEST_CASE("can_connect answers yes or gives the reason") {
  Graph g;
  g.add_node("a", "core.Counter");
  g.add_node("c", "core.Constant");
  g.add_node("x", "core.Scale");
  g.add_node("y", "core.Scale");
  g.add_node("s", "core.Sink");
  REQUIRE(g.can_connect({"a", "out"}, {"x", "in"}));
  auto r = g.can_connect({"c", "out"}, {"x", "in"});
  REQUIRE_FALSE(r);
  REQUIRE(r.reason == "type mismatch: output 'c.out' is Float, input 'x.in' expects Int");
  REQUIRE(g.can_connect({"x", "in"}, {"y", "in"}).reason.find("is an input") != std::string::npos);
  REQUIRE(g.can_connect({"a", "out"}, {"q", "in"}).reason == "no node 'q'");
  g.add_link("a.out", "x.in");
  g.add_link("x.out", "y.in");
  REQUIRE(g.can_connect({"c", "out"}, {"s", "in"}));  // Float into Any
  auto second = g.can_connect({"a", "out"}, {"x", "in"});
  REQUIRE(second.reason.find("already has a link from 'a.out'") != std::string::npos);
  g.remove_link({"a", "out"}, {"x", "in"});
  auto cyc = g.can_connect({"y", "out"}, {"x", "in"});
  REQUIRE(cyc.reason.find("would make a cycle") != std::string::npos);
  REQUIRE_THROWS_AS(g.add_link("c.out", "x.in"), std::invalid_argument);
  REQUIRE_THROWS_AS(g.add_node("a", "core.Counter"), std::invalid_argument);
  REQUIRE(g.unique_id("a") == "a_2");
  REQUIRE(g.remove_node("x"));
  REQUIRE(g.links().empty());
}

TEST_CASE("command-line param values are converted by the declared type") {
  ParamDecl i = ParamDecl::integer("n", 1, "");
  REQUIRE(param_value_from_text(i, "42") == 42);
  REQUIRE_THROWS_WITH(param_value_from_text(i, "4x"), "expected an integer, found '4x'");
  ParamDecl f = ParamDecl::real("x", 1, "");
  REQUIRE(param_value_from_text(f, "0.25") == 0.25);
  ParamDecl b = ParamDecl::boolean("b", false, "");
  REQUIRE(param_value_from_text(b, "true") == true);
  ParamDecl v = ParamDecl::vec3("p", {}, "");
  REQUIRE(param_value_from_text(v, "1,2,3") == json::array({1.0, 2.0, 3.0}));
  ParamDecl s = ParamDecl::path("p", "", "");
  REQUIRE(param_value_from_text(s, "data/x") == "data/x");
}
