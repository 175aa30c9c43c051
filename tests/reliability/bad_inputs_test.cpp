// tests/reliability/bad_inputs_test.cpp — runs every malformed input of tests/bad_inputs/ (see its
// manifest.json) through the cathflow CLI: each must end with the expected exit code (2: invalid,
// nothing run; 3: a node failed), print every expected message fragment, not crash (no signal,
// no sanitizer report), and leave no output file behind (the --out folder stays empty and nothing
// appears beside the inputs). Also runs the graph corpus of tests/core/graph/bad_graphs.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <regex>

#include "core/graph/graph_io.hpp"
#include "reliability/reliability_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;

namespace {
const fs::path kCorpus = source_dir() / "tests" / "bad_inputs";

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (std::size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size())
    s.replace(p, from.size(), to);
}

// Substitutes {input} and {segment} in every string of a JSON value.
json substitute(json j, const std::string& input, const std::string& segment) {
  if (j.is_string()) {
    std::string s = j.get<std::string>();
    replace_all(s, "{input}", input);
    replace_all(s, "{segment}", segment);
    return s;
  }
  if (j.is_array() || j.is_object())
    for (auto& v : j) v = substitute(v, input, segment);
  return j;
}

// Puts a file's bytes into a POSIX shared-memory segment (a frame producer's malformed ring).
void make_segment(const std::string& name, const std::string& bytes) {
  ::shm_unlink(name.c_str());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  REQUIRE(fd >= 0);
  REQUIRE(::ftruncate(fd, static_cast<off_t>(bytes.size())) == 0);
  REQUIRE(::pwrite(fd, bytes.data(), bytes.size(), 0) == static_cast<ssize_t>(bytes.size()));
  ::close(fd);
}

bool crashed(const ChildResult& r) {
  return r.exit_code >= 128 || r.output.find("Sanitizer") != std::string::npos ||
         r.output.find("runtime error:") != std::string::npos ||
         r.output.find("terminate called") != std::string::npos;
}

std::vector<std::string> files_under(const fs::path& dir) {
  std::vector<std::string> f;
  if (!fs::exists(dir)) return f;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (!e.is_directory()) f.push_back(fs::relative(e.path(), dir).string());
  return f;
}
}  // namespace

TEST_CASE(
    "Every malformed input of tests/bad_inputs gives its exit code and message, no crash, "
    "no outputs",
    "[reliability][bad_inputs]") {
  const json manifest = json::parse(read_text(kCorpus / "manifest.json"));
  const json& templates = manifest.at("templates");
  const auto inputs_before = snapshot(kCorpus);
  const fs::path work = temp_dir("reliability_bad_inputs");
  struct Prepared {
    json c;
    std::string name, kind, segment;
    std::vector<std::string> args;
    fs::path out;
    Child child;
  };
  std::vector<Prepared> all;
  std::map<std::string, int> per_kind;
  for (const json& c : manifest.at("cases")) {
    Prepared p;
    p.c = c;
    p.name = c.at("name");
    p.kind = c.at("kind");
    ++per_kind[p.kind];
    const std::string input = (kCorpus / c.at("input").get<std::string>()).string();
    p.segment = "/cathflow-badin-" + std::to_string(::getpid()) + "-" + p.name;
    p.out = work / p.name / "out";
    fs::create_directories(p.out);
    if (c.contains("command")) {
      for (const auto& a : substitute(c.at("command"), input, p.segment))
        p.args.push_back(a.get<std::string>());
    } else {
      const json graph =
          substitute(templates.at(c.at("template").get<std::string>()), input, p.segment);
      const fs::path g = work / p.name / "graph.json";
      write_file_atomic(g, graph.dump(2) + "\n");
      p.args = {"run", g.string()};
    }
    if (!p.args.empty() && p.args[0] == "run")
      p.args.insert(p.args.end(), {"--out", p.out.string()});
    all.push_back(std::move(p));
  }
  // Four CLI runs at a time (each is mostly start-up: loading the node libraries).
  for (std::size_t first = 0; first < all.size(); first += 4) {
    const std::size_t last = std::min(all.size(), first + 4);
    for (std::size_t i = first; i < last; ++i) {
      if (all[i].c.contains("segment_from"))
        make_segment(all[i].segment, read_text(kCorpus / all[i].c.at("input")));
      all[i].child = start_cli(all[i].args, 0);
    }
    for (std::size_t i = first; i < last; ++i) {
      Prepared& p = all[i];
      const ChildResult r = wait_cli(p.child, 120);
      if (p.c.contains("segment_from")) ::shm_unlink(p.segment.c_str());
      std::string cmd;
      for (const auto& a : p.args) cmd += a + " ";
      INFO("case " << p.name << " (" << p.kind << "): cathflow " << cmd << "\n" << r.output);
      std::vector<int> codes;
      for (const auto& e : p.c.at("exit")) codes.push_back(e.get<int>());
      CHECK(std::find(codes.begin(), codes.end(), r.exit_code) != codes.end());
      CHECK_FALSE(crashed(r));
      for (const auto& m : p.c.at("messages")) {
        INFO("expected message: " << m.get<std::string>());
        CHECK(r.output.find(m.get<std::string>()) != std::string::npos);
      }
      INFO("left in --out: " << files_under(p.out).size() << " files");
      CHECK(files_under(p.out).empty());
    }
  }
  const std::size_t n = all.size();
  CHECK(snapshot(kCorpus) == inputs_before);  // nothing written beside the inputs
  // Every kind of malformed input the issues name is represented.
  for (const char* k : {"graph", "dicom", "ecg", "calibration", "frame_header", "session"}) {
    INFO("kind " << k);
    CHECK(per_kind[k] >= 1);
  }
  CHECK(n >= 30u);
}

TEST_CASE("The malformed graphs of tests/core/graph/bad_graphs fail cleanly through the CLI",
          "[reliability][bad_inputs]") {
  const fs::path dir = source_dir() / "tests" / "core" / "graph" / "bad_graphs";
  const json expected = json::parse(read_text(dir / "expected.json"));
  const fs::path work = temp_dir("reliability_bad_graphs");
  std::vector<std::pair<std::string, json>> cases;
  for (const auto& [file, messages] : expected.items())
    if (!file.starts_with("_")) cases.emplace_back(file, messages);
  for (std::size_t first = 0; first < cases.size(); first += 4) {
    const std::size_t last = std::min(cases.size(), first + 4);
    std::vector<Child> children;
    for (std::size_t i = first; i < last; ++i) {
      const fs::path out = work / cases[i].first;
      fs::create_directories(out);
      children.push_back(
          start_cli({"run", (dir / cases[i].first).string(), "--out", out.string()}, 0));
    }
    for (std::size_t i = first; i < last; ++i) {
      const ChildResult r = wait_cli(children[i - first], 120);
      INFO(cases[i].first << "\n" << r.output);
      CHECK(r.exit_code == 2);
      CHECK_FALSE(crashed(r));
      for (const auto& m : cases[i].second)
        CHECK(r.output.find(m.get<std::string>()) != std::string::npos);
      CHECK(files_under(work / cases[i].first).empty());
    }
  }
  const std::size_t n = cases.size();
  CHECK(n >= 30u);
}
