// apps/cathflow/cli.hpp — how a subcommand joins the `cathflow` command line.
//
// A subcommand is one .cpp file in apps/cathflow/ that registers a setup function:
//
//   static cathflow::cli::Action setup_phantom(CLI::App& app) {
//     auto* cmd = app.add_subcommand("phantom", "Write the synthetic beating-heart cine MRI");
//     auto opts = std::make_shared<Options>();
//     cmd->add_option("--out", opts->out, "output folder")->required();
//     return {cmd, [opts] { return run_phantom(*opts); }};
//   }
//   CATHFLOW_CLI_COMMAND(setup_phantom);
//
// The action returns the process exit code: 0 ok; 2 bad usage or invalid input files (nothing
// run); 3 a node failed at run time. Actions must not throw for bad input: print a message that
// names the file, field, what was expected and what was found, and return 2.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace cathflow::cli {

struct Action {
  CLI::App* command = nullptr;
  std::function<int()> run;
};
using Setup = Action (*)(CLI::App&);

void register_command(Setup setup);

struct CommandRegistrar {
  explicit CommandRegistrar(Setup s) { register_command(s); }
};

}  // namespace cathflow::cli

#define CATHFLOW_CLI_CONCAT2(a, b) a##b
#define CATHFLOW_CLI_CONCAT(a, b) CATHFLOW_CLI_CONCAT2(a, b)
#define CATHFLOW_CLI_COMMAND(fn) \
  static const ::cathflow::cli::CommandRegistrar CATHFLOW_CLI_CONCAT(cathflow_cmd_, __COUNTER__)(fn)
