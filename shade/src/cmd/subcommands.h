// The subcommands of ooc-shade, each declared on the CLI11 app by one function.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace ooc::shade::cmd {

// A subcommand: its CLI11 app, whose flags are bound to state the run function owns, and what
// runs it once the command line is parsed. run returns the exit code; it throws ooc::Error (and
// std::bad_alloc) for main to report.
struct Subcommand {
  CLI::App* cli;
  std::function<int()> run;
};

// render_commands.cpp: work on an archive on this host.
Subcommand AddRenderCommand(CLI::App& app);
Subcommand AddPlanCommand(CLI::App& app);
Subcommand AddMergeCommand(CLI::App& app);
Subcommand AddCompareCommand(CLI::App& app);
// service_commands.cpp: the daemon and its shell client (docs/serve.md).
Subcommand AddServeCommand(CLI::App& app);
Subcommand AddSubmitCommand(CLI::App& app);
Subcommand AddStatusCommand(CLI::App& app);
Subcommand AddFetchCommand(CLI::App& app);

}  // namespace ooc::shade::cmd
