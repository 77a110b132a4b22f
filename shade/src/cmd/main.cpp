// ooc-shade: the shading service. `render` renders one view of an archive; `serve` is the
// daemon of DESIGN §7. Thin main: parse flags, call ooc_shade, map errors to exit codes.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/format/version.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/strategies/plan.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/serve.h"

namespace {

// `serve` and its shell client `submit`, `status`, `fetch` (DESIGN §7, docs/serve.md).
struct ServiceCommands {
  ooc::shade::ServeOptions serve;
  std::string on_term = "finish";
  long long result_ttl = 3600;
  ooc::shade::ClientOptions client;
  std::string archive, view, strategy, eviction, device_budget, id, stats;
  std::filesystem::path output;
  double error = -1;
  bool exact = false, aovs = false, json = false, wait = false;
  CLI::App *serve_cmd = nullptr, *submit_cmd = nullptr, *status_cmd = nullptr, *fetch_cmd = nullptr;

  void AddClientOptions(CLI::App* c) {
    if (const char* env = std::getenv("OOC_SHADE_SERVER")) client.server = env;
    c->add_option("--server", client.server, "Daemon URL (default $OOC_SHADE_SERVER or http://127.0.0.1:8080)");
    c->add_option("--token-file", client.token_file, "File holding the daemon's Bearer token");
  }

  void Add(CLI::App& app) {
    serve_cmd = app.add_subcommand("serve", "Run the HTTP/JSON rendering daemon (docs/serve.md)");
    serve_cmd->add_option("--root", serve.root, "Serve only archives under this folder")->required();
    serve_cmd->add_option("--listen", serve.listen, "HOST:PORT (default 127.0.0.1:8080; port 0 = any free port)");
    serve_cmd->add_option("--token-file", serve.token_file, "Require 'Authorization: Bearer TOKEN' (needed off loopback)");
    serve_cmd->add_option("--max-queue", serve.max_queue, "Waiting jobs before 429 (default 16)")->check(CLI::PositiveNumber);
    serve_cmd->add_option("--result-ttl", result_ttl, "Seconds finished jobs are kept (default 3600)")->check(CLI::NonNegativeNumber);
    serve_cmd->add_option("--on-term", on_term, "SIGTERM: finish or cancel the running job (default finish)")
        ->check(CLI::IsMember({"finish", "cancel"}));
    serve_cmd->add_option("--port-file", serve.port_file, "Write the bound port here once listening");
    serve_cmd->add_option("--device", serve.device, "Vulkan device index or name substring");

    submit_cmd = app.add_subcommand("submit", "Submit a render job to a daemon; prints its id");
    AddClientOptions(submit_cmd);
    submit_cmd->add_option("--archive", archive, "Archive path relative to the daemon's --root")->required();
    submit_cmd->add_option("--view", view, "View name (default main)");
    submit_cmd->add_option("--strategy", strategy, "Graph traversal strategy")
        ->check(CLI::IsMember({"naive1", "naive2", "mst", "local", "ant", "sweep", "random", "auto"}));
    submit_cmd->add_option("--eviction", eviction, "Buffer eviction: min (default) or lru")
        ->check(CLI::IsMember({"min", "lru"}));
    submit_cmd->add_option("--device-budget", device_budget, "Peak device memory, e.g. 256MiB");
    submit_cmd->add_option("--error", error, "Lightcut relative error threshold")->check(CLI::Range(0.0, 1.0));
    submit_cmd->add_flag("--exact", exact, "Sum every VPL at every sample");
    submit_cmd->add_flag("--aovs", aovs, "Add the AOV layers to the EXR");
    submit_cmd->add_flag("--json", json, "Print the server's answer as JSON");

    status_cmd = app.add_subcommand("status", "Print a job's state and progress");
    AddClientOptions(status_cmd);
    status_cmd->add_option("ID", id, "Job id")->required();
    status_cmd->add_flag("--json", json, "Print the status JSON");
    status_cmd->add_flag("--wait", wait, "Wait until the job is done, failed or cancelled");

    fetch_cmd = app.add_subcommand("fetch", "Download a finished job's image (and stats)");
    AddClientOptions(fetch_cmd);
    fetch_cmd->add_option("ID", id, "Job id")->required();
    fetch_cmd->add_option("-o,--output", output, "OpenEXR file to write")->required();
    fetch_cmd->add_option("--stats", stats, "Also write the stats JSON here");
    fetch_cmd->add_flag("--wait", wait, "Wait for the job to finish first");
  }

  // Returns the exit code, or -1 when none of these subcommands was given.
  int Run() {
    using namespace ooc;
    if (*serve_cmd) {
      serve.on_term = on_term == "cancel" ? shade::OnTerm::kCancel : shade::OnTerm::kFinish;
      serve.result_ttl = std::chrono::seconds(result_ttl);
      return shade::RunServe(serve);
    }
    if (*submit_cmd) {
      nlohmann::json job = {{"archive", archive}};
      if (!view.empty()) job["view"] = view;
      if (!strategy.empty()) job["strategy"] = strategy;
      if (!eviction.empty()) job["eviction"] = eviction;
      if (!device_budget.empty()) job["device_budget"] = device_budget;
      if (error >= 0) job["error"] = error;
      if (exact) job["exact"] = true;
      if (aovs) job["aovs"] = true;
      const nlohmann::json r = shade::SubmitJob(client, job);
      if (json) std::cout << r.dump(2) << "\n";
      else std::cout << r.value("id", std::string()) << "\n";
      return 0;
    }
    if (*status_cmd) {
      const nlohmann::json s = wait ? shade::WaitForJob(client, id) : shade::GetJobStatus(client, id);
      if (json) std::cout << s.dump(2) << "\n";
      else std::cout << s.value("state", std::string()) << " " << s.value("progress", 0.0) << "\n";
      return 0;
    }
    if (*fetch_cmd) {
      if (wait) {
        const nlohmann::json s = shade::WaitForJob(client, id);
        if (s.value("state", std::string()) == "cancelled") ThrowBadArguments("job " + id + " was cancelled");
      }
      shade::FetchJob(client, id, output, stats);
      return 0;
    }
    return -1;
  }
};

// The plan record as a table (the --json record has every field).
void PrintPlan(const nlohmann::json& r) {
  const nlohmann::json& g = r["graph"];
  auto bytes = [](const nlohmann::json& b) { return ooc::FormatBytes(b.get<std::uint64_t>()); };
  std::cout << "view " << r["view"].get<std::string>() << " on " << r["device_name"].get<std::string>() << ": budget "
            << bytes(r["budget_bytes"]) << " (reserve " << bytes(r["reserve_bytes"]) << ", least "
            << bytes(r["min_budget_bytes"]) << "), compulsory I/O " << bytes(r["unique_bytes"]) << "\n"
            << g["vertices"] << " vertices, " << g["submatrices"] << " submatrices, " << g["light_blocks"]
            << " light blocks (" << bytes(g["light_bytes"]) << "), " << g["mesh_blocks"] << " mesh blocks ("
            << bytes(g["mesh_bytes"]) << "), states " << bytes(g["state_bytes"]) << "; mesh blocks per submatrix: median "
            << g["mesh_blocks_per_submatrix"]["median"] << ", p90 " << g["mesh_blocks_per_submatrix"]["p90"] << ", max "
            << g["mesh_blocks_per_submatrix"]["max"] << "\n";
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
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  CLI::App app{"ooc-shade: render out-of-core many-lights archives with Vulkan compute"};
  app.footer(kExitCodeHelp);
  app.set_version_flag("--version", std::string("ooc-shade ") + OOC_VERSION_STRING);
  app.require_subcommand(1);

  shade::RenderOptions o;
  std::string budget;
  auto* render = app.add_subcommand("render", "Render one view of ARCHIVE to an OpenEXR image");
  render->add_option("ARCHIVE", o.archive, "Archive written by ooc-prep build")->required();
  render->add_option("-o,--output", o.output, "OpenEXR image to write (float RGB)")->required();
  render->add_option("--view", o.view, "View name (default main)");
  render->add_option("--device-budget", budget, "Peak device memory, e.g. 256MiB (default: the device's)");
  // Strategies and their parameters (issue 5; docs/strategies.md has the defaults' measurements).
  shade::StrategyParams& sp = o.strategy_params;
  std::string local_cost = "buffer";
  render->add_option("--strategy", o.strategy,
                     "Graph traversal: naive1, naive2, mst, local, ant (the seed's), sweep (batches swept mesh block "
                     "by mesh block), random (a baseline), or auto (default: the rule measured in "
                     "docs/strategies.md)")
      ->check(CLI::IsMember({"naive1", "naive2", "mst", "local", "ant", "sweep", "random", "auto"}));
  std::string eviction = "min";
  render->add_option("--eviction", eviction,
                     "Which block the device buffer gives up for a load: min (default: the one the travel path "
                     "uses farthest ahead) or lru (the seed's least recently used)")
      ->check(CLI::IsMember({"min", "lru"}));
  std::string cut_state = "stored";
  render->add_option("--cut-state", cut_state,
                     "What a submatrix's state keeps between its vertices: stored (default: its samples' cuts) or "
                     "recomputed (only occlusion bits, 8-16x smaller; the cut is recomputed at every vertex)")
      ->check(CLI::IsMember({"stored", "recomputed"}));
  render->add_option("--strategy-seed", sp.seed, "Seed of the strategies' RANDOM (default 1)");
  render->add_option("--local-cost", local_cost,
                     "local's cost: buffer (bytes the simulated buffer loads, default) or distance (the seed's "
                     "sum of distances to the in-core vertices)")
      ->check(CLI::IsMember({"buffer", "distance"}));
  render->add_option("--ants", sp.ants, "ant: NUM_ANT per iteration (default 8)")->check(CLI::Range(1u, 4096u));
  render->add_option("--ant-iterations", sp.ant_iterations, "ant: MAX_ITERATIONS per subgraph (default 4)")
      ->check(CLI::Range(1u, 100000u));
  render->add_option("--subgraph-size", sp.subgraph_size, "ant: vertices per subgraph (default 128)")
      ->check(CLI::Range(2u, 4096u));
  render->add_option("--alpha", sp.alpha, "ant: exponent of the distance term (default 2)")->check(CLI::NonNegativeNumber);
  render->add_option("--beta", sp.beta, "ant: exponent of the pheromone term (default 1)")->check(CLI::NonNegativeNumber);
  render->add_option("--theta", sp.theta, "ant: distance scale in bytes (default 0 = the mean block size)")
      ->check(CLI::NonNegativeNumber);
  render->add_option("--gamma", sp.gamma, "ant: bytes added to each distance (default 0 = theta/64)")
      ->check(CLI::NonNegativeNumber);
  render->add_option("--evaporation", sp.evaporation, "ant: pheromone share lost per iteration (default 0.5)")
      ->check(CLI::Range(0.0, 1.0));
  render->add_option("--ant-threads", sp.threads, "ant: threads (default 0 = min(ants, hardware threads))");
  render->add_option("--error", o.error, "Lightcut relative error threshold (default 0.01)")
      ->check(CLI::Range(0.0f, 1.0f));
  render->add_flag("--exact", o.exact, "Sum every VPL at every sample (no lightcuts)");
  render->add_option("--stats", o.stats, "Write the stats record (JSON) here");
  render->add_option("--png", o.png, "Also write a tonemapped sRGB PNG preview");
  render->add_flag("--aovs", o.aovs, "Add the direct, indirect, emission and cut_size layers to the EXR (README: AOV layers)");
  render->add_option("--device", o.device, "Vulkan device index or name substring (default: prefer discrete)");
  render->add_option("--effects", o.effects,
                     "Force effects on or off for experiments: glossy=on|off, occlusion=on|off, "
                     "visible_emitters=on|off (comma-separated; default: what prep's scene analysis decided)");

  // plan: the render's graph at a budget, every strategy predicted, nothing shaded.
  shade::RenderOptions po;
  std::string plan_budget, plan_strategies = "naive1,local,sweep,ant,auto", plan_eviction = "min";
  bool plan_json = false;
  auto* plan = app.add_subcommand("plan", "Predict each strategy's I/O for a view at a device budget, without rendering");
  plan->add_option("ARCHIVE", po.archive, "Archive written by ooc-prep build")->required();
  plan->add_option("--view", po.view, "View name (default main)");
  plan->add_option("--device-budget", plan_budget, "Peak device memory, e.g. 256MiB (default: the device's)");
  plan->add_option("--strategies", plan_strategies,
                   "Comma-separated strategies to predict, or all (default naive1,local,sweep,ant,auto)");
  plan->add_option("--eviction", plan_eviction, "The eviction the searches judge paths by (default min); both are reported")
      ->check(CLI::IsMember({"min", "lru"}));
  plan->add_option("--strategy-seed", po.strategy_params.seed, "Seed of the strategies' RANDOM (default 1)");
  plan->add_flag("--exact", po.exact, "Plan the --exact passes (every VPL at every sample)");
  std::string plan_cut_state = "stored";
  plan->add_option("--cut-state", plan_cut_state, "Plan states of stored (default) or recomputed cuts, as for render")
      ->check(CLI::IsMember({"stored", "recomputed"}));
  plan->add_option("--device", po.device, "Vulkan device index or name substring (default: prefer discrete)");
  plan->add_flag("--json", plan_json, "Print the plan record as JSON on stdout");

  std::string cmp_test, cmp_ref;
  bool cmp_json = false;
  auto* compare = app.add_subcommand("compare", "Error metrics of TEST.exr against REF.exr (scenes/README.md)");
  compare->add_option("TEST", cmp_test, "Image to measure")->required();
  compare->add_option("REF", cmp_ref, "Reference image")->required();
  compare->add_flag("--json", cmp_json, "Print JSON on stdout");
  ServiceCommands service;
  service.Add(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : int(ExitCode::kBadArguments);
  }

  try {
    if (const int rc = service.Run(); rc >= 0) return rc;
    if (*render) {
      if (!budget.empty()) o.device_budget = ParseSize(budget, "--device-budget");
      sp.local_cost = local_cost == "distance" ? shade::LocalCost::kDistance : shade::LocalCost::kBuffer;
      o.eviction = shade::ParseEviction(eviction);
      o.cut_state = shade::ParseCutState(cut_state);
      shade::Render(o);
    } else if (*plan) {
      if (!plan_budget.empty()) po.device_budget = ParseSize(plan_budget, "--device-budget");
      po.eviction = shade::ParseEviction(plan_eviction);
      po.cut_state = shade::ParseCutState(plan_cut_state);
      const nlohmann::json r = shade::Plan(po, shade::ParseStrategyList(plan_strategies));
      if (plan_json) {
        std::cout << r.dump(2) << "\n";
      } else {
        PrintPlan(r);
      }
    } else if (*compare) {
      const shade::ExrImage t = shade::ReadExr(cmp_test), r = shade::ReadExr(cmp_ref);
      if (t.width != r.width || t.height != r.height)
        ThrowBadInput(cmp_test + ": " + std::to_string(t.width) + "x" + std::to_string(t.height) + " but " + cmp_ref +
                      " is " + std::to_string(r.width) + "x" + std::to_string(r.height));
      const nlohmann::json m = shade::ToJson(shade::CompareImages(t.rgb, r.rgb));
      if (cmp_json) std::cout << m.dump(2) << "\n";
      else
        for (const auto& [k, v] : m.items()) std::cout << k << " " << v << "\n";
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "ooc-shade: error: %s\n", e.what());
    return int(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "ooc-shade: error: out of host memory\n");
    return int(ExitCode::kResourceLimit);
  }
  return 0;
}
