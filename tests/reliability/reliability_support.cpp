// tests/reliability/reliability_support.cpp — child-process CLI runs for the fault-injection
// tests (see reliability_support.hpp).
#include "reliability/reliability_support.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "support/test_support.hpp"

namespace fs = std::filesystem;

namespace cathflow::test {

Child start_cli(const std::vector<std::string>& args, long fsize_limit_bytes) {
  const std::string exe = (binary_dir() / "bin" / "cathflow").string();
  std::vector<std::string> argv_s{exe};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    if (fsize_limit_bytes > 0) {
      ::signal(SIGXFSZ, SIG_IGN);
      rlimit rl{static_cast<rlim_t>(fsize_limit_bytes), static_cast<rlim_t>(fsize_limit_bytes)};
      ::setrlimit(RLIMIT_FSIZE, &rl);
    }
    // A clean signal state for the CLI (Catch2 may have installed handlers).
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execv(exe.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  return Child{pid, fds[0]};
}

ChildResult wait_cli(Child c, double timeout_s) {
  ChildResult r;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  char buf[4096];
  bool open = true;
  while (open) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) {
      ::kill(c.pid, SIGKILL);
      r.output += "\n[test: killed after " + std::to_string(timeout_s) + " s]\n";
      break;
    }
    pollfd p{c.out_fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(std::min<long long>(left, 200))) > 0) {
      const ssize_t n = ::read(c.out_fd, buf, sizeof buf);
      if (n <= 0)
        open = false;
      else
        r.output.append(buf, static_cast<std::size_t>(n));
    }
  }
  ::close(c.out_fd);
  int status = 0;
  ::waitpid(c.pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

ChildResult run_cli(const std::vector<std::string>& args, long fsize_limit_bytes,
                    double timeout_s) {
  return wait_cli(start_cli(args, fsize_limit_bytes), timeout_s);
}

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
