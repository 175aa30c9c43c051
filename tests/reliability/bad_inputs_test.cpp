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
  int n = 0;
  std::map<std::string, int> per_kind;
  for (const json& c : manifest.at("cases")) {
    const std::string name = c.at("name");
    const std::string kind = c.at("kind");
    ++per_kind[kind];
    const std::string input = (kCorpus / c.at("input").get<std::string>()).string();
    const std::string segment = "/cathflow-badin-" + std::to_string(::getpid()) + "-" + name;
    if (c.contains("segment_from")) make_segment(segment, read_text(kCorpus / c.at("input")));
    const fs::path out = work / name / "out";
    fs::create_directories(out);
    std::vector<std::string> args;
    if (c.contains("command")) {
      for (const auto& a : substitute(c.at("command"), input, segment))
        args.push_back(a.get<std::string>());
    } else {
      const json graph =
          substitute(templates.at(c.at("template").get<std::string>()), input, segment);
      const fs::path g = work / name / "graph.json";
      write_file_atomic(g, graph.dump(2) + "\n");
      args = {"run", g.string()};
    }
    if (!args.empty() && args[0] == "run") args.insert(args.end(), {"--out", out.string()});
    const ChildResult r = run_cli(args, 0, 60);
    if (c.contains("segment_from")) ::shm_unlink(segment.c_str());
    INFO("case " << name << " (" << kind << "): cathflow " << [&] {
      std::string s;
      for (const auto& a : args) s += a + " ";
      return s;
    }() << "\n" << r.output);
    std::vector<int> codes;
    for (const auto& e : c.at("exit")) codes.push_back(e.get<int>());
    CHECK(std::find(codes.begin(), codes.end(), r.exit_code) != codes.end());
    CHECK_FALSE(crashed(r));
    for (const auto& m : c.at("messages")) {
      INFO("expected message: " << m.get<std::string>());
      CHECK(r.output.find(m.get<std::string>()) != std::string::npos);
    }
    INFO("left in --out: " << files_under(out).size() << " files");
    CHECK(files_under(out).empty());
    ++n;
  }
  CHECK(snapshot(kCorpus) == inputs_before);  // nothing written beside the inputs
  // Every kind of malformed input the issues name is represented.
  for (const char* k : {"graph", "dicom", "ecg", "calibration", "frame_header", "session"}) {
    INFO("kind " << k);
    CHECK(per_kind[k] >= 1);
  }
  CHECK(n >= 30);
}

TEST_CASE("The malformed graphs of tests/core/graph/bad_graphs fail cleanly through the CLI",
          "[reliability][bad_inputs]") {
  const fs::path dir = source_dir() / "tests" / "core" / "graph" / "bad_graphs";
  const json expected = json::parse(read_text(dir / "expected.json"));
  const fs::path work = temp_dir("reliability_bad_graphs");
  int n = 0;
  for (const auto& [file, messages] : expected.items()) {
    if (file.starts_with("_")) continue;
    const fs::path out = work / file;
    fs::create_directories(out);
    const ChildResult r = run_cli({"run", (dir / file).string(), "--out", out.string()}, 0, 60);
    INFO(file << "\n" << r.output);
    CHECK(r.exit_code == 2);
    CHECK_FALSE(crashed(r));
    for (const auto& m : messages) CHECK(r.output.find(m.get<std::string>()) != std::string::npos);
    CHECK(files_under(out).empty());
    ++n;
  }
  CHECK(n >= 30);
}
