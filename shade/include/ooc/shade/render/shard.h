// Shards of one frame: the view's submatrices cut into N sets of about equal predicted cost.
//
// A frame is a sum over independent submatrices (the partition of the light transport matrix),
// so `ooc-shade render --shard I/N` walks the travel graph of shard I's submatrices only and
// writes their sum; `ooc-shade merge` adds the N partial images into the frame (merge.h). The
// sets come from a time model of the shading kernels and of the reads, fed with quantities that
// do not depend on the device (sample counts, cut capacities, payload bytes), so every node
// computes the same partition whatever its GPU, and merge checks that the sets it receives
// cover the view once.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <string_view>
#include <vector>

namespace ooc::shade {

// Shard `index` of `count`, 1-based as written on the command line ("2/3").
struct ShardSpec {
  std::uint32_t index = 1, count = 1;
  bool operator==(const ShardSpec&) const = default;
};

// Parses "I/N" with 1 <= I <= N <= kMaxShards. Throws kBadArguments naming `what` (the flag or
// JSON pointer) otherwise.
inline constexpr std::uint32_t kMaxShards = 1024;
ShardSpec ParseShard(std::string_view text, std::string_view what);

// Seconds per kernel invocation, per scheduled vertex and per byte read, by which the shards are
// balanced and their speed-up predicted. The defaults are measured with lavapipe on the 2-core
// development machine (docs/cluster.md): each kernel's device time over its invocations
// (`plan`'s counts) on the Cornell box and the bunny box, the host's time per vertex beyond the
// kernels (recording, submitting, waiting), and what a render costs that shades nothing (the
// device, the pipelines, the resident buffers, RESOLVE). Only their ratios move the partition;
// `bench/cluster_bench.py` fits them to a machine.
struct ShardCostModel {
  double lightcuts_s = 25e-6;     // SAMPLELIGHTCUTS: per sample of a pass
  double visibility_s = 0.7e-6;   // VISIBILITYTEST: per sample x cut entry, per vertex with a mesh block
  double integrate_s = 10e-6;     // INTEGRATE: per sample of a pass
  double vertex_s = 0.3e-3;       // per scheduled vertex
  double read_bytes_per_s = 1e9;  // a node reading blocks from the shared file system
  double fixed_s = 0.5;           // per render, whatever it shades
};
nlohmann::json ToJson(const ShardCostModel& model);

// What one view submatrix costs: the kernels' invocations and the vertices its passes launch (as
// `plan` counts them) and the blocks its vertices load.
struct SubmatrixWork {
  std::uint64_t lightcuts = 0, visibility = 0, integrate = 0;  // invocations
  std::uint64_t vertices = 0;                                  // scheduled vertices of its passes
  std::uint32_t light_block = 0;
  std::vector<std::uint32_t> mesh_blocks;  // the ones that load (not the empty block)
};

// One shard: its submatrices (ascending) and what the model predicts for it.
struct ShardLoad {
  std::vector<std::uint32_t> submatrices;
  std::uint64_t lightcuts = 0, visibility = 0, integrate = 0;  // invocations
  std::uint64_t vertices = 0;
  std::uint64_t read_bytes = 0;  // every block its submatrices need, once (the compulsory I/O)
  double kernel_s = 0, read_s = 0;
  double predicted_s(const ShardCostModel& m) const { return m.fixed_s + kernel_s + read_s; }
};
nlohmann::json ToJson(const ShardLoad& load, const ShardCostModel& model);

// The kernel and per-vertex seconds of one submatrix under `model`.
double KernelSeconds(const SubmatrixWork& w, const ShardCostModel& model);

// Cuts `work` (per view submatrix) into `count` shards (count >= 1): the submatrices ordered by
// light block (view order inside one), cut into consecutive runs whose largest predicted time
// (kernels, plus each block the run reads once) is the least any such cut has, found by
// bisection. Consecutive runs keep the submatrices of a light block together, so the nodes read
// each light block once but where a cut falls inside it. Integer picoseconds throughout, so every
// node gets the same answer. Shards are empty only when count exceeds the submatrices. Block
// indices must be < the byte arrays' sizes (OOC_CHECK).
std::vector<ShardLoad> PartitionShards(std::span<const SubmatrixWork> work,
                                       std::span<const std::uint64_t> light_block_bytes,
                                       std::span<const std::uint64_t> mesh_block_bytes, std::uint32_t count,
                                       const ShardCostModel& model);

// `plan --shards`: for each count, the partition's shards and the predicted speed-up of the frame
// over one node (the one-node time over the slowest shard's), with the bytes all nodes read
// together over the bytes one node reads.
nlohmann::json ShardPlanJson(std::span<const SubmatrixWork> work,
                             std::span<const std::uint64_t> light_block_bytes,
                             std::span<const std::uint64_t> mesh_block_bytes,
                             std::span<const std::uint32_t> counts, const ShardCostModel& model);

// Submatrix ids as ascending [first, last] runs ([[0,3],[7,7]]), the form shard headers carry,
// and back. FromRuns throws kBadInput naming `where` for runs that are not ascending, disjoint
// pairs below `limit`.
nlohmann::json ToRuns(std::span<const std::uint32_t> ascending);
std::vector<std::uint32_t> FromRuns(const nlohmann::json& runs, std::uint32_t limit,
                                    const std::string& where);

}  // namespace ooc::shade
