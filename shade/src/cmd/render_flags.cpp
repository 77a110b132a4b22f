// The flags `render`, `plan` and `submit` share (render_flags.h), their help from the name tables.
#include "render_flags.h"

#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/core/eviction.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade::cmd {

void AddRenderFlags(CLI::App& cmd, RenderCommand command, RenderFlags& f) {
  const bool here = command != RenderCommand::kSubmit;  // a local archive, this host's device
  const bool image = command != RenderCommand::kPlan;   // shades: strategy, error, AOVs matter
  RenderOptions& o = f.options;
  f.command = command;
  f.eviction = EvictionName(o.eviction);
  f.cut_state = CutStateName(o.cut_state);
  if (here) cmd.add_option("ARCHIVE", o.archive, "Archive written by ooc-prep build")->required();
  if (command == RenderCommand::kRender)
    cmd.add_option("-o,--output", o.output, "OpenEXR image to write (float RGB)")->required();
  cmd.add_option("--view", o.view, "View name (default main)");
  cmd.add_option("--device-budget", f.device_budget,
                 "Peak device memory, e.g. 256MiB (default: the device's)");
  cmd.add_option("--host-budget", f.host_budget,
                 "Host memory for the render, e.g. 4GiB: what shade holds for the whole render (the view's "
                 "samples, graphs, framebuffer, outputs) plus a cache of prepared blocks between the disk "
                 "and the device in the rest, evicted as --eviction says (default: no cache, each block "
                 "read from disk at every load); below the least it needs: exit 5 naming that size");
  if (image)
    cmd.add_option("--strategy", o.strategy,
                   ChoiceHelp("Graph traversal", kStrategyChoices, ParseStrategy(o.strategy)))
        ->check(CLI::IsMember(ChoiceNames(kStrategyChoices)));
  std::string eviction =
      ChoiceHelp("Which block the device buffer gives up for a load", kEvictionChoices, o.eviction);
  if (command == RenderCommand::kPlan) eviction += "; the searches judge paths by it, both are reported";
  cmd.add_option("--eviction", f.eviction, eviction)->check(CLI::IsMember(ChoiceNames(kEvictionChoices)));
  if (here) {
    cmd.add_option(
           "--cut-state", f.cut_state,
           ChoiceHelp("What a submatrix's state keeps between its vertices", kCutStateChoices, o.cut_state))
        ->check(CLI::IsMember(ChoiceNames(kCutStateChoices)));
    cmd.add_option("--strategy-seed", o.strategy_params.seed, "Seed of the strategies' RANDOM (default 1)");
  }
  if (image)
    cmd.add_option("--error", o.error, "Lightcut relative error threshold (default 0.01)")
        ->check(CLI::Range(0.0f, 1.0f));
  if (image)
    cmd.add_option("--min-distance", o.min_distance,
                   "Geometry-term bound: 1/d^2 with d clamped to at least F x the scene's size (default: "
                   "0.01 x (30000 / VPLs)^(1/4), at most 0.04)")
        ->check(CLI::Range(0.0f, 1.0f));
  if (command == RenderCommand::kRender || command == RenderCommand::kSubmit)
    cmd.add_option(
           "--clamp-compensation", f.clamp_compensation,
           "Give back the energy the geometry-term bound removes, spread over a few pixels of the "
           "same surface: auto (default: archives of 2+ bounces where the bound removed at least 0.1 % of "
           "the light; off in a --shard), on, off; stats clamping.compensated_luminance (docs/accuracy.md)")
        ->check(CLI::IsMember({"auto", "on", "off"}));
  cmd.add_flag("--exact", o.exact,
               command == RenderCommand::kPlan ? "Plan the --exact passes (every VPL at every sample)"
                                               : "Sum every VPL at every sample (no lightcuts)");
  if (image)
    cmd.add_flag("--aovs", o.aovs,
                 "Add the direct, indirect, emission and cut_size layers to the EXR (README: AOV layers)");
  if (image)
    cmd.add_option(
        "--shard", f.shard,
        "Shade shard I of N (e.g. 2/3): a partial image of the submatrices that shard's share of the "
        "predicted cost holds, for `ooc-shade merge` to sum with the others (docs/cluster.md)");
  if (here)
    cmd.add_option("--device", o.device, "Vulkan device index or name substring (default: prefer discrete)");
}

RenderOptions& RenderFlags::Resolve() {
  // CLI::Range lets 0 and nan through (nan fails no comparison); schemas/job.json refuses 0.
  if (!(options.error > 0 && options.error <= 1))
    ThrowBadArguments("--error: " + std::to_string(options.error) + " is not in (0, 1]");
  if (!(options.min_distance >= 0 && options.min_distance <= 1))
    ThrowBadArguments("--min-distance: " + std::to_string(options.min_distance) + " is not in [0, 1]");
  // An --effects list of only commas names no effect: a typo, not a request for the defaults.
  if (!options.effects.empty() && options.effects.find_first_not_of(',') == std::string::npos)
    ThrowBadArguments("--effects: '" + options.effects + "' names no effect (NAME=on|off,...)");
  if (command != RenderCommand::kSubmit && !device_budget.empty())
    options.device_budget = ParseSize(device_budget, "--device-budget");
  if (!host_budget.empty()) options.host_budget = ParseSize(host_budget, "--host-budget");
  if (!shard.empty()) options.shard = ParseShard(shard, "--shard");
  options.eviction = ParseEviction(eviction);
  options.clamp_compensation = ParseClampCompensation(clamp_compensation);
  options.cut_state = ParseCutState(cut_state);
  return options;
}

}  // namespace ooc::shade::cmd
