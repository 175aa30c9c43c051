// tests/reliability/reliability_support.hpp — helpers of the fault-injection tests: list a
// folder's files with their contents (to show earlier outputs stay intact). The CLI as a child
// process (start_cli, wait_cli, run_cli) is in support/process.hpp.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "support/process.hpp"

namespace cathflow::test {

/// Every regular file under `dir` (relative path -> contents).
std::map<std::string, std::string> snapshot(const std::filesystem::path& dir);
/// Files under `dir` whose names look like temporaries of an atomic write (".tmp", "~", ".part").
std::vector<std::string> temporaries(const std::filesystem::path& dir);

}  // namespace cathflow::test
