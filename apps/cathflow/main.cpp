// cathflow — the command line. Subcommands live in the other .cpp files of this folder and
// register themselves (cli.hpp). Exit codes: 0 ok; 2 bad usage or invalid graph/input files
// (nothing was run); 3 a node failed at run time; 4 stopped on request (SIGINT/SIGTERM).
#include <cstdio>
#include <exception>
#include <iostream>
#include <vector>

#include "cathflow/cli.hpp"
#include "core/sys/heap.hpp"

namespace cathflow::cli {

static std::vector<Setup>& setups() {
  static std::vector<Setup> s;
  return s;
}
void register_command(Setup setup) {
  setups().push_back(setup);
}

}  // namespace cathflow::cli

int main(int argc, char** argv) {
  cathflow::sys::keep_freed_memory_for_reuse();
  CLI::App app{
      "cathflow: cine cardiac MRI -> one surface mesh per heartbeat phase -> ECG-synchronised "
      "overlay on live X-ray fluoroscopy, as typed node graphs.\n"
      "Exit codes: 0 ok, 2 bad usage or invalid input (nothing run), 3 a node failed, 4 stopped.",
      "cathflow"};
  app.require_subcommand(1);
  std::vector<cathflow::cli::Action> actions;
  for (auto setup : cathflow::cli::setups()) actions.push_back(setup(app));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  try {
    for (auto& a : actions)
      if (a.command && a.command->parsed()) return a.run();
  } catch (const std::exception& e) {
    std::cerr << "cathflow: " << e.what() << "\n";
    return 2;
  }
  std::cerr << "cathflow: no subcommand given (see --help)\n";
  return 2;
}
