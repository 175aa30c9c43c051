// tests/support/test_support.hpp — helpers shared by the tests.
//
// - source_dir(), binary_dir(): the project's folders.
// - shared_data(rel): the path of a file in ../shared/data (or $CATHFLOW_SHARED_DATA), or nullopt
//   when the folder is absent; CATHFLOW_REQUIRE_SHARED_DATA(var, rel) skips the test case with a
//   clear message in that case.
// - temp_dir(name): a fresh, empty folder under the build tree.
// - cathflow_cli(args): runs build/bin/cathflow, returns exit code and combined output.
#pragma once

#include <catch2/catch.hpp>
#include <filesystem>
#include <optional>
#include <string>

namespace cathflow::test {

std::filesystem::path source_dir();
std::filesystem::path binary_dir();
std::optional<std::filesystem::path> shared_data(const std::string& rel = "");
std::filesystem::path temp_dir(const std::string& name);

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};
/// Runs a shell command line, capturing its output.
CommandResult run_command(const std::string& command_line);
/// Runs build/bin/cathflow with the given (already shell-quoted) arguments.
CommandResult cathflow_cli(const std::string& args);
std::string shell_quote(const std::string& s);
std::string read_text(const std::filesystem::path& p);

}  // namespace cathflow::test

/// Skips the rest of the test case (with a visible warning) when ../shared/data lacks `rel`.
#define CATHFLOW_REQUIRE_SHARED_DATA(var, rel)                                    \
  auto var##_opt = ::cathflow::test::shared_data(rel);                            \
  if (!var##_opt) {                                                               \
    WARN("skipped: ../shared/data/" << rel                                        \
                                    << " is absent (set CATHFLOW_SHARED_DATA or " \
                                       "check out shared/ beside the project)");  \
    return;                                                                       \
  }                                                                               \
  const std::filesystem::path var = *var##_opt
