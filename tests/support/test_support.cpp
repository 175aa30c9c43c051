// Implementation of the shared test helpers.
#include "support/test_support.hpp"

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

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

}  // namespace cathflow::test
