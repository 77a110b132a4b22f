// The ooc-shade subcommands that work on files of this host: render, plan, merge and compare.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/merge.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/strategies/plan.h"
#include "render_flags.h"
#include "subcommands.h"

namespace ooc::shade::cmd {
namespace {

// The plan record as a table (the --json record has every field).
void PrintPlan(const nlohmann::json& r) {
  const nlohmann::json& g = r["graph"];
  auto bytes = [](const nlohmann::json& b) { return FormatBytes(b.get<std::uint64_t>()); };
  std::cout << "view " << r["view"].get<std::string>() << " on " << r["device_name"].get<std::string>()
            << ": budget " << bytes(r["budget_bytes"]) << " (reserve " << bytes(r["reserve_bytes"])
            << ", least " << bytes(r["min_budget_bytes"]) << "), compulsory I/O " << bytes(r["unique_bytes"])
            << "\n"
            << g["vertices"] << " vertices, " << g["submatrices"] << " submatrices, " << g["light_blocks"]
            << " light blocks (" << bytes(g["light_bytes"]) << "), " << g["mesh_blocks"] << " mesh blocks ("
            << bytes(g["mesh_bytes"]) << "), states " << bytes(g["state_bytes"])
            << "; mesh blocks per submatrix: median " << g["mesh_blocks_per_submatrix"]["median"] << ", p90 "
            << g["mesh_blocks_per_submatrix"]["p90"] << ", max " << g["mesh_blocks_per_submatrix"]["max"]
            << "\n";
  std::printf("%-8s %-8s %14s %14s %9s\n", "strategy", "chosen", "I/O (min)", "I/O (lru)", "search s");
  for (const auto& s : r["strategies"]) {
    auto cell = [](const nlohmann::json& x) {
      char buf[32];
      if (x.is_null()) return std::string("rejected");
      std::snprintf(buf, sizeof buf, "%.3fx", x.get<double>());
      return std::string(buf);
    };
    std::printf("%-8s %-8s %14s %14s %9.3f\n", s["strategy"].get<std::string>().c_str(),
                s["chosen"].get<std::string>().c_str(), cell(s["amplification"]["min"]).c_str(),
                cell(s["amplification"]["lru"]).c_str(), s["search_s"].get<double>());
  }
  if (r.contains("kernels")) {
    std::cout << "kernels:";
    const char* sep = " ";
    for (const char* k : {"SAMPLELIGHTCUTS", "VISIBILITYTEST", "INTEGRATE"}) {
      const nlohmann::json& x = r["kernels"][k];
      std::cout << sep << k << " " << x["dispatches"] << " dispatches (" << x["invocations"]
                << " invocations)";
      sep = ", ";
    }
    std::cout << "\n";
  }
  if (r.contains("gpu_profile")) {
    const nlohmann::json& gpu = r["gpu_profile"];
    std::printf(
        "on %s (%s, %.3g GB/s, kernels %.3gx this machine): %.3f s predicted (kernels %.3f s, "
        "uploads %.3f s of %s, reads %.3f s, waiting %.3f s), bound by %s\n",
        gpu["profile"]["name"].get<std::string>().c_str(), bytes(gpu["profile"]["device_bytes"]).c_str(),
        gpu["profile"]["upload_bytes_per_s"].get<double>() / 1e9,
        gpu["profile"]["kernel_speedup"].get<double>(), gpu["predicted_s"].get<double>(),
        gpu["kernel_s"].get<double>(), gpu["upload_s"].get<double>(), bytes(gpu["uploaded_bytes"]).c_str(),
        gpu["read_s"].get<double>(), gpu["stall_s"].get<double>(), gpu["bound"].get<std::string>().c_str());
  }
  if (r.contains("shards")) {
    std::printf("%-7s %12s %9s %9s %14s %14s\n", "shards", "predicted s", "speed-up", "balance", "read (all)",
                "read (most)");
    for (const auto& c : r["shards"]["counts"])
      std::printf("%-7u %12.3f %8.2fx %9.3f %14s %14s\n", c["count"].get<unsigned>(),
                  c["predicted_s"].get<double>(), c["speedup"].get<double>(), c["balance"].get<double>(),
                  bytes(c["read_bytes"]).c_str(), bytes(c["max_node_read_bytes"]).c_str());
  }
  std::fflush(stdout);
}

// --shards: a comma-separated list of shard counts, each 1..kMaxShards.
std::vector<std::uint32_t> ParseShardCounts(const std::string& list) {
  std::vector<std::uint32_t> counts;
  if (list.empty()) return counts;
  std::size_t at = 0;
  while (at <= list.size()) {
    const std::size_t comma = std::min(list.find(',', at), list.size());
    const std::string item = list.substr(at, comma - at);
    std::uint32_t n = 0;
    const bool digits =
        !item.empty() && item.size() <= 9 && item.find_first_not_of("0123456789") == std::string::npos;
    if (digits) n = std::uint32_t(std::stoul(item));
    if (!digits || n < 1 || n > kMaxShards)
      ThrowBadArguments("--shards: '" + item + "' is not a shard count (1 to " + std::to_string(kMaxShards) +
                        ")");
    counts.push_back(n);
    at = comma + 1;
  }
  return counts;
}

}  // namespace

Subcommand AddRenderCommand(CLI::App& app) {
  struct State {
    RenderFlags flags;
    std::string local_cost;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("render", "Render one view of ARCHIVE to an OpenEXR image");
  RenderOptions& o = s->flags.options;
  AddRenderFlags(*cmd, RenderCommand::kRender, s->flags);
  // The strategies' parameters (docs/strategies.md has the defaults' measurements).
  StrategyParams& sp = o.strategy_params;
  s->local_cost = LocalCostName(sp.local_cost);
  cmd->add_option("--local-cost", s->local_cost, ChoiceHelp("local's cost", kLocalCostChoices, sp.local_cost))
      ->check(CLI::IsMember(ChoiceNames(kLocalCostChoices)));
  cmd->add_option("--ants", sp.ants, "ant: NUM_ANT per iteration (default 8)")->check(CLI::Range(1u, 4096u));
  cmd->add_option("--ant-iterations", sp.ant_iterations, "ant: MAX_ITERATIONS per subgraph (default 4)")
      ->check(CLI::Range(1u, 100000u));
  cmd->add_option("--subgraph-size", sp.subgraph_size, "ant: vertices per subgraph (default 128)")
      ->check(CLI::Range(2u, 4096u));
  cmd->add_option("--alpha", sp.alpha, "ant: exponent of the distance term (default 2)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--beta", sp.beta, "ant: exponent of the pheromone term (default 1)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--theta", sp.theta, "ant: distance scale in bytes (default 0 = the mean block size)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--gamma", sp.gamma, "ant: bytes added to each distance (default 0 = theta/64)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--evaporation", sp.evaporation, "ant: pheromone share lost per iteration (default 0.5)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--ant-threads", sp.threads, "ant: threads (default 0 = min(ants, hardware threads))");
  cmd->add_option("--ant-max-steps", sp.ant_max_steps,
                  "ant: stop iterating once the ants' draws (ants x n x n per iteration of an n-vertex "
                  "subgraph) would pass this, keeping the best path so far (default 0 = no cap)");
  cmd->add_option("--stats", o.stats, "Write the stats record (JSON) here");
  cmd->add_option("--png", o.png, "Also write a tonemapped sRGB PNG preview");
  cmd->add_option("--effects", o.effects,
                  "Force effects on or off for experiments: glossy=on|off, occlusion=on|off, "
                  "visible_emitters=on|off, textures=on|off (comma-separated; default: what prep's scene "
                  "analysis decided)");
  return {cmd, [s] {
            RenderOptions& options = s->flags.Resolve();
            options.strategy_params.local_cost = ParseLocalCost(s->local_cost);
            Render(options);
            return 0;
          }};
}

Subcommand AddPlanCommand(CLI::App& app) {
  struct State {
    RenderFlags flags;
    std::string strategies = "naive1,local,sweep,ant,auto";
    std::string shards;
    std::string gpu_profile, kernel_stats;
    bool json = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand(
      "plan", "Predict each strategy's I/O for a view at a device budget, without rendering");
  AddRenderFlags(*cmd, RenderCommand::kPlan, s->flags);
  cmd->add_option("--strategies", s->strategies,
                  "Comma-separated strategies to predict, or all (default naive1,local,sweep,ant,auto)");
  cmd->add_option(
      "--shards", s->shards,
      "Comma-separated shard counts (e.g. 1,2,4,8): how `render --shard` would cut the frame, each "
      "shard's predicted time and reads, and the predicted speed-up (docs/cluster.md)");
  cmd->add_option("--gpu-profile", s->gpu_profile,
                  "Predict the render's time on another device: a preset (gtx680, h100) and/or "
                  "key=value items (memory=SIZE, pcie=GB/s, disk=GB/s, speedup=X over this machine's "
                  "kernels, vertex_us, fixed_s, lightcuts_us, visibility_us, integrate_us), e.g. "
                  "gtx680,speedup=30. Simulates the profile's memory unless --device-budget is given "
                  "(docs/bench-render.md)");
  cmd->add_option("--strategy", s->flags.options.strategy,
                  "With --gpu-profile: the travel path its timeline follows, searched per window as the "
                  "render would (default auto; naive1 searches nothing, for graphs too large for auto's "
                  "search)")
      ->check(CLI::IsMember(ChoiceNames(kStrategyChoices)));
  cmd->add_option("--kernel-stats", s->kernel_stats,
                  "With --gpu-profile: a render's --stats file of this view on this machine, whose "
                  "kernel times per planned invocation replace the profile's per-invocation costs");
  cmd->add_flag("--json", s->json, "Print the plan record as JSON on stdout");
  return {
      cmd, [s] {
        RenderOptions options = s->flags.Resolve();
        std::optional<GpuProfile> gpu;
        if (!s->gpu_profile.empty()) {
          gpu = ParseGpuProfile(s->gpu_profile, "--gpu-profile");
          if (options.device_budget == 0) options.device_budget = gpu->device_bytes;
          if (options.device_budget == 0)
            ThrowBadArguments(
                "--gpu-profile: the device's memory is needed (a preset, memory=SIZE or --device-budget)");
          gpu->device_bytes = options.device_budget;
          gpu->kernel_stats = s->kernel_stats;
        } else if (!s->kernel_stats.empty()) {
          ThrowBadArguments("--kernel-stats needs --gpu-profile");
        }
        const nlohmann::json r = Plan(options, ParseStrategyList(s->strategies), ParseShardCounts(s->shards),
                                      gpu ? &*gpu : nullptr);
        if (s->json)
          std::cout << r.dump(2) << "\n";
        else
          PrintPlan(r);
        return 0;
      }};
}

Subcommand AddMergeCommand(CLI::App& app) {
  struct State {
    std::vector<std::string> parts;
    MergeOptions options;
    bool json = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Sum the partial images of `render --shard I/N` into the frame one render gives (docs/cluster.md)");
  cmd->add_option("PARTS", s->parts, "The N shards' EXRs, in any order")->required();
  cmd->add_option("-o,--output", s->options.output, "OpenEXR image to write")->required();
  cmd->add_option("--stats", s->options.stats, "Write the merged stats record (JSON) here");
  cmd->add_option("--png", s->options.png, "Also write a tonemapped sRGB PNG preview");
  cmd->add_flag("--json", s->json, "Print the merged stats record as JSON on stdout");
  return {cmd, [s] {
            s->options.parts.assign(s->parts.begin(), s->parts.end());
            const nlohmann::json merged = MergeShards(s->options);
            if (s->json) std::cout << merged.dump(2) << "\n";
            return 0;
          }};
}

Subcommand AddCompareCommand(CLI::App& app) {
  struct State {
    std::string test, ref;
    bool json = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd =
      app.add_subcommand("compare", "Error metrics of TEST.exr against REF.exr (scenes/README.md)");
  cmd->add_option("TEST", s->test, "Image to measure")->required();
  cmd->add_option("REF", s->ref, "Reference image")->required();
  cmd->add_flag("--json", s->json, "Print JSON on stdout");
  return {cmd, [s] {
            const ExrImage t = ReadExr(s->test), r = ReadExr(s->ref);
            if (t.width != r.width || t.height != r.height)
              ThrowBadInput(s->test + ": " + std::to_string(t.width) + "x" + std::to_string(t.height) +
                            " but " + s->ref + " is " + std::to_string(r.width) + "x" +
                            std::to_string(r.height));
            const nlohmann::json m = ToJson(CompareImages(t.rgb, r.rgb));
            if (s->json)
              std::cout << m.dump(2) << "\n";
            else
              for (const auto& [k, v] : m.items()) std::cout << k << " " << v << "\n";
            return 0;
          }};
}

}  // namespace ooc::shade::cmd
