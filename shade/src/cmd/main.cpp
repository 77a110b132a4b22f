// ooc-shade: the shading program. main parses the command line, runs the subcommand given (one
// function each, subcommands.h) and maps errors to exit codes.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <new>
#include <string>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/format/version.h"
#include "subcommands.h"

int main(int argc, char** argv) {
  using namespace ooc;
  using namespace ooc::shade::cmd;
  CLI::App app{"ooc-shade: render out-of-core many-lights archives with Vulkan compute"};
  app.footer(kExitCodeHelp);
  app.set_version_flag("--version", std::string("ooc-shade ") + OOC_VERSION_STRING);
  app.require_subcommand(1);
  const std::vector<Subcommand> subcommands = {
      AddRenderCommand(app), AddPlanCommand(app),   AddMergeCommand(app),  AddCompareCommand(app),
      AddServeCommand(app),  AddSubmitCommand(app), AddStatusCommand(app), AddFetchCommand(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : int(ExitCode::kBadArguments);
  }
  try {
    for (const Subcommand& s : subcommands)
      if (*s.cli) return s.run();
  } catch (const Error& e) {
    std::fprintf(stderr, "ooc-shade: error: %s\n", e.what());
    return int(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "ooc-shade: error: out of host memory\n");
    return int(ExitCode::kResourceLimit);
  }
  return 0;
}
