// tests/editor/document_test.cpp — the editor's document without a window: every edit is
// checked by core, undone and redone exactly; dirty flag; save/load round trip; copy/paste;
// auto layout; procedure-mode lock.
#include "editor/document.hpp"

#include <catch2/catch.hpp>

#include "core/graph/graph_io.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::editor;

namespace {
std::string text(const Document& d) {
  return graph_to_json_text(d.graph());
}

Document diamond() {
  Document d;
  REQUIRE(d.open(test::source_dir() / "graphs/diamond_demo.json"));
  return d;
}
}  // namespace

TEST_CASE("every edit is one undo step that restores the graph exactly", "[editor][document]") {
  Document d = diamond();
  CHECK_FALSE(d.dirty());
  std::vector<std::string> states{text(d)};
  std::string id;
  REQUIRE(d.add_node("core.Scale", {500, 320}, {}, &id));
  CHECK(id == "scale");
  states.push_back(text(d));
  REQUIRE(d.add_link({"numbers", "out"}, {"scale", "in"}));
  states.push_back(text(d));
  REQUIRE(d.set_param("scale", "factor", 7));
  states.push_back(text(d));
  REQUIRE(d.move_nodes({{"scale", Point{520, 340}}}));
  states.push_back(text(d));
  REQUIRE(d.remove_link({"numbers", "out"}, {"scale", "in"}));
  states.push_back(text(d));
  REQUIRE(d.rename_node("double", "twice"));
  states.push_back(text(d));
  std::vector<std::string> pasted;
  REQUIRE(d.paste(d.copy({"triple", "twice"}), {0, 300}, &pasted));
  CHECK(pasted == std::vector<std::string>{"triple_2", "twice_2"});
  states.push_back(text(d));
  REQUIRE(d.remove_nodes({"add"}));
  states.push_back(text(d));
  CHECK(d.dirty());
  CHECK(d.undo_depth() == states.size() - 1);
  for (std::size_t i = states.size() - 1; i > 0; --i) {
    REQUIRE(d.undo());
    CHECK(text(d) == states[i - 1]);
  }
  CHECK_FALSE(d.can_undo());
  CHECK_FALSE(d.dirty());  // back at the state that was opened
  for (std::size_t i = 1; i < states.size(); ++i) {
    REQUIRE(d.redo());
    CHECK(text(d) == states[i]);
  }
  CHECK_FALSE(d.can_redo());
}

TEST_CASE("a refused link carries core's reason and changes nothing", "[editor][document]") {
  Document d = diamond();
  REQUIRE(d.add_node("core.Constant", {0, 400}, "k"));
  const std::string before = text(d);
  const std::size_t depth = d.undo_depth();
  // Float into an Int input: a type mismatch, judged by core.
  const ConnectCheck core_says = d.graph().can_connect({"k", "out"}, {"triple", "in"});
  REQUIRE_FALSE(core_says.ok);
  EditResult r = d.add_link({"k", "out"}, {"triple", "in"});
  CHECK_FALSE(r.ok);
  CHECK(r.message == core_says.reason);
  // A second link into a linked input and a cycle are refused the same way.
  for (auto [from, to] : std::vector<std::pair<PortRef, PortRef>>{
           {{"double", "out"}, {"add", "a"}}, {{"add", "sum"}, {"numbers", "out"}}}) {
    const ConnectCheck c = d.graph().can_connect(from, to);
    REQUIRE_FALSE(c.ok);
    EditResult e = d.add_link(from, to);
    CHECK_FALSE(e.ok);
    CHECK(e.message == c.reason);
  }
  CHECK(text(d) == before);
  CHECK(d.undo_depth() == depth);
}

TEST_CASE("invalid param values are refused with the validator's message", "[editor][document]") {
  Document d = diamond();
  const NodeDecl* counter = NodeRegistry::instance().find("core.Counter");
  REQUIRE(counter);
  const ParamDecl* count = counter->find_param("count");
  REQUIRE(count);
  for (json bad : {json(-5), json("ten"), json(1.5)}) {
    const std::string expected = check_param_value(*count, bad);
    REQUIRE_FALSE(expected.empty());
    EditResult r = d.set_param("numbers", "count", bad);
    CHECK_FALSE(r.ok);
    CHECK_THAT(r.message, Catch::Contains(expected));
    CHECK_THAT(r.message, Catch::Contains("numbers"));
  }
  EditResult r = d.set_param("numbers", "nope", 1);
  CHECK_FALSE(r.ok);
  CHECK_THAT(r.message, Catch::Contains("params are: count"));
  CHECK(d.graph().find_node("numbers")->params["count"] == 20);
  CHECK_FALSE(d.can_undo());
}

TEST_CASE("one slider drag is one undo step", "[editor][document]") {
  Document d = diamond();
  for (int v = 3; v <= 9; ++v) REQUIRE(d.set_param("triple", "factor", v, "triple.factor#1"));
  REQUIRE(d.set_param("triple", "factor", 11, "triple.factor#2"));
  CHECK(d.undo_depth() == 2);
  REQUIRE(d.undo());
  CHECK(d.graph().find_node("triple")->params["factor"] == 9);
  REQUIRE(d.undo());
  CHECK(d.graph().find_node("triple")->params["factor"] == 3);  // the file's value
}

TEST_CASE("save is atomic and round-trips; dirty follows saves and undo", "[editor][document]") {
  const auto dir = test::temp_dir("editor_document_save");
  Document d = diamond();
  REQUIRE(d.add_node("core.Sink", {900, 300}, "extra"));
  REQUIRE(d.add_link({"add", "sum"}, {"extra", "in"}));
  REQUIRE(d.set_param("extra", "format", "csv"));
  CHECK(d.dirty());
  CHECK(d.title() == "diamond_demo.json *");
  const auto file = dir / "built.json";
  REQUIRE(d.save_as(file));
  CHECK_FALSE(d.dirty());
  CHECK(d.title() == "built.json");
  LoadResult back = load_and_validate(file);
  CHECK(back.ok());
  CHECK(graph_to_json_text(back.graph) == text(d));
  CHECK(test::read_text(file) == text(d));
  // Undo after a save makes the document differ from the file again.
  REQUIRE(d.undo());
  CHECK(d.dirty());
  REQUIRE(d.redo());
  CHECK_FALSE(d.dirty());
  // A save into a folder that does not exist fails and keeps the old file name.
  EditResult bad = d.save_as(dir / "missing" / "x.json");
  CHECK_FALSE(bad.ok);
  CHECK_THAT(bad.message, Catch::Contains("missing"));
  CHECK(d.file() == file);
  // Opening a file that is not a graph is refused and leaves the document alone.
  test::run_command("echo 'not json' > " + test::shell_quote((dir / "bad.json").string()));
  EditResult o = d.open(dir / "bad.json");
  CHECK_FALSE(o.ok);
  CHECK_THAT(o.message, Catch::Contains("bad.json"));
  CHECK(d.file() == file);
}

TEST_CASE("auto layout places nodes by topological depth", "[editor][document]") {
  Document d;
  const auto dir = test::temp_dir("editor_document_layout");
  // A graph without positions, as the CLI or a person might write it.
  Graph g;
  g.add_node("src", "core.Counter");
  g.add_node("a", "core.Scale");
  g.add_node("b", "core.Scale");
  g.add_node("sum", "core.Add");
  g.add_link("src.out", "a.in");
  g.add_link("src.out", "b.in");
  g.add_link("a.out", "sum.a");
  g.add_link("b.out", "sum.b");
  save_graph(g, dir / "nopos.json");
  REQUIRE(d.open(dir / "nopos.json"));
  CHECK_FALSE(d.dirty());
  CHECK_FALSE(d.can_undo());
  auto x = [&](const char* id) { return node_pos(*d.graph().find_node(id))->x; };
  auto y = [&](const char* id) { return node_pos(*d.graph().find_node(id))->y; };
  CHECK(x("src") < x("a"));
  CHECK(x("a") == x("b"));
  CHECK(y("a") != y("b"));
  CHECK(x("b") < x("sum"));
}

TEST_CASE("paste renames clashing ids and keeps inner links only", "[editor][document]") {
  Document d = diamond();
  const std::string clip = d.copy({"numbers", "triple"});
  std::vector<std::string> ids;
  REQUIRE(d.paste(clip, {0, 400}, &ids));
  REQUIRE(ids.size() == 2);
  CHECK(ids[0] == "numbers_2");
  const auto& links = d.graph().links();
  CHECK(std::count_if(links.begin(), links.end(), [](const Link& l) {
          return l.from.node == "numbers_2" && l.to.node == "triple_2";
        }) == 1);
  CHECK(node_pos(*d.graph().find_node("numbers_2"))->y ==
        node_pos(*d.graph().find_node("numbers"))->y + 400);
  EditResult r = d.paste("{\"nodes\": 3}", {0, 0});
  CHECK_FALSE(r.ok);
  CHECK_THAT(r.message, Catch::Contains("clipboard"));
}

TEST_CASE("procedure mode locks every edit", "[editor][document]") {
  Document d = diamond();
  d.set_locked(true);
  const std::string before = text(d);
  CHECK_FALSE(d.add_node("core.Sink", {0, 0}).ok);
  CHECK_FALSE(d.remove_nodes({"add"}).ok);
  CHECK_FALSE(d.set_param("numbers", "count", 3).ok);
  CHECK_FALSE(d.add_link({"numbers", "out"}, {"sums", "in"}).ok);
  CHECK_FALSE(d.auto_layout().ok);
  CHECK_THAT(d.rename_node("add", "plus").message, Catch::Contains("locked"));
  CHECK(text(d) == before);
}

TEST_CASE("save-as elsewhere keeps relative paths naming the same files", "[editor][document]") {
  const auto dir = test::temp_dir("editor_document_rebase");
  std::filesystem::create_directories(dir / "a" / "data");
  std::filesystem::create_directories(dir / "b" / "deeper");
  test::run_command("echo x > " + test::shell_quote((dir / "a" / "data" / "rec.csv").string()));
  Graph g;
  g.add_node("poses", "devices.TrackingStream", json{{"path", "data/rec.csv"}});
  save_graph(g, dir / "a" / "g.json");
  Document d;
  REQUIRE(d.open(dir / "a" / "g.json"));
  EditResult r = d.save_as(dir / "b" / "deeper" / "g.json");
  REQUIRE(r);
  CHECK_THAT(r.message, Catch::Contains("1 relative path"));
  CHECK(d.graph().find_node("poses")->params["path"] == "../../a/data/rec.csv");
  LoadResult back = load_graph(dir / "b" / "deeper" / "g.json");
  REQUIRE(back.ok());
  CHECK(back.graph.find_node("poses")->params["path"] == "../../a/data/rec.csv");
}
