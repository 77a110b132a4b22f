// Options of one render: the flags of `ooc-shade render`, and the body of a serve job.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "ooc/format/open_beneath.h"
#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/render/shard.h"
#include "ooc/shade/strategies/strategy.h"

namespace ooc::shade {

// The archive and its view's graph file, opened before the render (serve opens them beneath
// --root when the job is posted, so swapping a path for a symlink afterwards changes nothing).
struct OpenedFiles {
  UniqueFd archive;
  UniqueFd graph;           // empty when graph_error says why
  std::string graph_error;  // Render throws it (kBadInput) where it would read the graph
  // The view chunk the manifest named when the graph file was opened: `ooc-prep view --replace`
  // may give the view another one (and graph file) before the job runs, which Render refuses.
  std::optional<std::uint64_t> view_chunk;
};

// --clamp-compensation and the job's clamp_compensation (clamp_compensation.h in
// shade/src/render): auto, on, off.
enum class ClampCompensation { kAuto, kOn, kOff };
inline const char* ClampCompensationName(ClampCompensation mode) {
  return mode == ClampCompensation::kOn ? "on" : mode == ClampCompensation::kOff ? "off" : "auto";
}
// "on" and "off"; anything else is auto (the flag and the job schema admit only the three names).
inline ClampCompensation ParseClampCompensation(std::string_view name) {
  return name == "on"    ? ClampCompensation::kOn
         : name == "off" ? ClampCompensation::kOff
                         : ClampCompensation::kAuto;
}

struct RenderOptions {
  std::filesystem::path archive;
  std::filesystem::path output;     // -o OUT.exr
  std::string view = "main";        // --view
  std::uint64_t device_budget = 0;  // --device-budget; 0 = the device's own limit
  // --host-budget: shade's host memory (host_budget.h), the rest of it a cache of prepared
  // blocks between the disk and the device (host_block_cache.h); 0 = no cache, as before.
  std::uint64_t host_budget = 0;
  std::string strategy = "auto";  // --strategy (auto: the measured rule, docs/strategies.md)
  // --strategy-seed, --ants, --ant-iterations, --subgraph-size, --alpha, --beta, --theta,
  // --gamma, --evaporation, --ant-threads, --local-cost. Render fills in .buffer.
  StrategyParams strategy_params;
  // --eviction: which block the in-core buffer gives up for a load (eviction.h). min, the
  // default, evicts by the known path's next uses; lru is the paper's.
  Eviction eviction = Eviction::kMin;
  float error = 0.01f;  // --error: lightcut relative error threshold
  // --min-distance F: the geometry-term bound as a fraction of the scene's size; 0 = by the
  // archive's VPL count (MinDistanceFraction, min_distance.h).
  float min_distance = 0;
  // --clamp-compensation: give back the energy that bound removes (clamp_compensation.h):
  // auto (archives of 2+ bounces where it removed at least 0.1 % of the light), on, off.
  ClampCompensation clamp_compensation = ClampCompensation::kAuto;
  bool exact = false;           // --exact: every VPL at every sample
  std::filesystem::path stats;  // --stats STATS.json (empty: none)
  std::filesystem::path png;    // --png PREVIEW.png (empty: none)
  bool aovs = false;            // --aovs: direct, indirect, emission, cut_size layers
  std::string device;           // --device: index or name substring; empty = prefer discrete
  std::string effects;          // --effects NAME=on|off[,...]: force an effect
  // 32-bit cut entries in every pass, even where 16 bits hold the light block's indices
  // (shading_layout.glsl). No flag: tests render both formats and compare.
  bool wide_cut_entries = false;
  // VISIBILITYTEST's invocations: one per sample looping over its cut entries (true) or one per
  // (sample, entry) (false); nullopt: by the device (the loop on CPU devices such as lavapipe).
  // The same image either way. No flag: tests render both and compare.
  std::optional<bool> visibility_per_sample;
  // --cut-state: stored (the paper's: a submatrix's state keeps its samples' cuts from its first
  // vertex to its last) or recomputed (the state keeps only occlusion bits and SAMPLELIGHTCUTS
  // runs again at every vertex; shading_layout.glsl).
  CutState cut_state = CutState::kStored;
  // --shard I/N: shade only shard I's submatrices (shard.h) into a partial image that
  // `ooc-shade merge` sums with the others; unset: the whole frame.
  std::optional<ShardSpec> shard;
  // Hooks for `serve` (shade/src/service/job_queue.cpp); unset for `render`. Both are called on the
  // rendering thread after every scheduled vertex, and cancelled also between the slices a
  // vertex's VISIBILITYTEST then runs in (about 0.1 s each). progress gets the fraction of
  // vertices done (0..1); when cancelled returns true, Render throws RenderCancelled, and
  // unwinding frees the job's device memory (RAII).
  std::function<void(double)> progress;
  std::function<bool()> cancelled;
  // When set, Render reads these descriptors and opens no path (`archive` only names it in
  // messages).
  std::shared_ptr<const OpenedFiles> opened;
};

// Thrown by Render when RenderOptions::cancelled returned true. Not an ooc::Error: a cancel is
// no failure class, and nothing but the daemon's job runner ever sets the hook.
struct RenderCancelled : std::runtime_error {
  RenderCancelled() : std::runtime_error("the render was cancelled") {}
};

}  // namespace ooc::shade
