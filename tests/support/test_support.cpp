// Implementation of the shared test helpers.
#include "support/test_support.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "support/process.hpp"

namespace cathflow::test {

std::filesystem::path source_dir() {
  return CATHFLOW_SOURCE_DIR;
}
std::filesystem::path binary_dir() {
  return CATHFLOW_BINARY_DIR;
}

std::optional<std::filesystem::path> shared_data(const std::string& rel) {
  std::filesystem::path root;
  if (const char* env = std::getenv("CATHFLOW_SHARED_DATA"); env && *env)
    root = env;
  else
    root = source_dir().parent_path() / "shared" / "data";
  const auto p = rel.empty() ? root : root / rel;
  if (!std::filesystem::exists(p)) return std::nullopt;
  return p;
}

std::filesystem::path temp_dir(const std::string& name) {
  const auto p = binary_dir() / "test-tmp" / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

std::string shell_quote(const std::string& s) {
  std::string r = "'";
  for (char c : s) {
    if (c == '\'')
      r += "'\\''";
    else
      r += c;
  }
  return r + "'";
}

CommandResult run_command(const std::string& command_line) {
  CommandResult r;
  const std::string cmd = command_line + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

CommandResult cathflow_cli(const std::string& args) {
  return run_command(shell_quote((binary_dir() / "bin" / "cathflow").string()) + " " + args);
}

std::string read_text(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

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

bool blocks_signal(int pid, int sig) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("SigBlk:", 0) == 0) {
      const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
      // A thread being created blocks every signal for a moment (glibc's pthread_create, a
      // sanitizer's own threads): that is not the CLI's run mask, which blocks a few.
      return ((mask >> (sig - 1)) & 1ULL) && __builtin_popcountll(mask) < 32;
    }
  return false;
}

bool wait_until_blocks_signal(int pid, int sig, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!blocks_signal(pid, sig)) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return true;
}

}  // namespace cathflow::test
