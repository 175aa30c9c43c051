// tests/reliability/reliability_support.hpp — helpers of the fault-injection tests: run the
// cathflow CLI as a child process (so a test can signal it or limit its resources), and list a
// folder's files with their contents (to show earlier outputs stay intact).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace cathflow::test {

struct Child {
  int pid = -1;
  int out_fd = -1;  // the child's stdout + stderr
};
struct ChildResult {
  int exit_code = -1;  // exit status, or 128 + signal when killed
  std::string output;
};

/// Starts bin/cathflow with `args`. fsize_limit_bytes > 0 applies RLIMIT_FSIZE (no file may grow
/// beyond it: writes fail with EFBIG as on a full disk; SIGXFSZ is ignored so the error reaches
/// the program instead of killing it).
Child start_cli(const std::vector<std::string>& args, long fsize_limit_bytes = 0);
/// Waits for the child (at most timeout_s, then SIGKILL) and collects its output.
ChildResult wait_cli(Child c, double timeout_s = 120);
/// Convenience: start and wait.
ChildResult run_cli(const std::vector<std::string>& args, long fsize_limit_bytes = 0,
                    double timeout_s = 120);

/// Every regular file under `dir` (relative path -> contents).
std::map<std::string, std::string> snapshot(const std::filesystem::path& dir);
/// Files under `dir` whose names look like temporaries of an atomic write (".tmp", "~", ".part").
std::vector<std::string> temporaries(const std::filesystem::path& dir);

}  // namespace cathflow::test
