// The flags of a render that `render`, `plan` and `submit` share, each declared once.
#pragma once

#include <CLI/CLI.hpp>
#include <iterator>
#include <string>
#include <string_view>
#include <vector>

#include "ooc/shade/render/render_options.h"

namespace ooc::shade::cmd {

// The names of a choice table (kStrategyChoices, kEvictionChoices, ...), for CLI::IsMember.
template <typename Table>
std::vector<std::string> ChoiceNames(const Table& table) {
  std::vector<std::string> names;
  for (const auto& c : table) names.emplace_back(c.name);
  return names;
}

// A flag's help from its choice table: "INTRO: a (help), b (default: help) or c (help)".
template <typename Table, typename Value>
std::string ChoiceHelp(std::string_view intro, const Table& table, Value default_value) {
  std::string help = std::string(intro) + ": ";
  for (std::size_t i = 0; i < std::size(table); ++i) {
    if (i > 0) help += i + 1 == std::size(table) ? " or " : ", ";
    help += std::string(table[i].name) + " (" + (table[i].value == default_value ? "default: " : "") +
            table[i].help + ")";
  }
  return help;
}

// The commands that take a render's options, each a subset of the flags.
enum class RenderCommand {
  kRender,  // renders on this host: all of them, and -o
  kPlan,    // predicts on this host: not --strategy (it has --strategies), --error or --aovs
  kSubmit,  // sends a job to a daemon: what schemas/job.json holds; its --archive is its own
};

// One RenderOptions the flags are bound to, and the flags that stay text until Resolve.
struct RenderFlags {
  RenderCommand command = RenderCommand::kRender;
  RenderOptions options;
  std::string device_budget;                // as written: render and plan parse it, submit sends it so
  std::string host_budget;                  // as written; parsed by Resolve for every command
  std::string eviction, cut_state;          // names from kEvictionChoices, kCutStateChoices
  std::string shard;                        // --shard I/N as written
  std::string clamp_compensation = "auto";  // --clamp-compensation auto|on|off (render only)

  // Moves the text flags into options: the eviction and cut-state names, the shard, and for
  // render and plan the device budget. Throws ooc::Error kBadArguments for a budget that is no
  // size or a shard that is not I/N.
  RenderOptions& Resolve();
};

// Adds the flags `command` takes to `cmd`, bound to `flags`, which must outlive the parse.
void AddRenderFlags(CLI::App& cmd, RenderCommand command, RenderFlags& flags);

}  // namespace ooc::shade::cmd
