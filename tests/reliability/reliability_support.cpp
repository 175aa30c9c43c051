// tests/reliability/reliability_support.cpp — folder snapshots for the fault-injection tests
// (see reliability_support.hpp).
#include "reliability/reliability_support.hpp"

#include "support/test_support.hpp"

namespace fs = std::filesystem;

namespace cathflow::test {

std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> m;
  if (!fs::exists(dir)) return m;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = read_text(e.path());
  return m;
}

std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> t;
  if (!fs::exists(dir)) return t;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp") != std::string::npos || n.ends_with("~") || n.ends_with(".part"))
      t.push_back(fs::relative(e.path(), dir).string());
  }
  return t;
}

}  // namespace cathflow::test
