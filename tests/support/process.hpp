// tests/support/process.hpp — the cathflow CLI as a child process, for tests that signal it,
// limit its resources or watch it while it runs (implemented in test_support.cpp).
#pragma once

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
/// True once process `pid`'s main thread blocks `sig` (and not every signal, as a thread does for
/// a moment while it creates another). The CLI does so just before its run starts
/// and from then turns the signal into a clean stop; before that the signal still has its default
/// action (start-up — loading every node library, validating — takes seconds under load or a
/// sanitizer, so a test that signals the CLI waits for this instead of a fixed delay).
bool blocks_signal(int pid, int sig);
/// Polls blocks_signal() every 50 ms for at most timeout_s; its last answer.
bool wait_until_blocks_signal(int pid, int sig, double timeout_s = 30);

}  // namespace cathflow::test
