// PARTITIONMATRIX (Algorithm 2 of the paper): the light transport matrix (surface samples x VPLs)
// cut into submatrices by the simultaneous traversal of the sample tree and the light tree,
// each with the bit array of mesh chunks its shadow rays may hit, each fitting the device
// budget (format/footprint.h).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/layout.h"
#include "ooc/prep/view/sample_tree.h"
#include "ooc/prep/view/shaft.h"

namespace ooc::prep {

// Graph-id widths of the paper's "Data Layout of the Graph" (bits 13-31 of a graph node:
// submatrix index).
inline constexpr std::uint32_t kMaxSubmatrices = 1u << 19;

// A node of the two-level light hierarchy. chunk == kTopLevelChunk: an internal node of the
// top-level tree over VPL chunks; otherwise a node of that VPL chunk's tree. `node` is a child
// reference of that tree: kLightLeafBit | leaf index for a VPL, else an internal node index.
// A top-level leaf (naming a chunk) is always canonicalised to {chunk, chunk tree's root}.
inline constexpr std::uint32_t kTopLevelChunk = 0xFFFFFFFFu;
struct LightNodeRef {
  std::uint32_t chunk = kTopLevelChunk;
  std::uint32_t node = layout::kInvalidIndex;
  bool IsVpl() const { return chunk != kTopLevelChunk && (node & layout::kLightLeafBit) != 0; }
  friend bool operator==(const LightNodeRef&, const LightNodeRef&) = default;
};

struct LightNodeInfo {
  Bounds3 bounds;                 // bounds of the VPL positions below
  float cone[4] = {0, 0, 1, -2};  // normal cone (cos < -1: all directions)
  float energy[3] = {0, 0, 0};
  std::uint64_t leaf_count = 0;  // VPLs below (1 for a VPL)
  bool is_leaf = true;           // a single VPL: cannot be split
  LightNodeRef child[2];         // valid when !is_leaf
};

// The light hierarchy as PartitionMatrix sees it: nodes by reference. Implementations must be
// safe to call concurrently from several threads (Node is const and must not mutate).
// The number of internal nodes below a node is leaf_count - 1 (every tree is full binary).
class LightHierarchy {
 public:
  virtual ~LightHierarchy() = default;
  virtual LightNodeRef Root() const = 0;  // {kTopLevelChunk, kInvalidIndex} when there are no VPLs
  virtual LightNodeInfo Node(LightNodeRef ref) const = 0;
  virtual std::uint64_t VplCount() const = 0;
};

// The light hierarchy over in-memory trees: `top` (leaf references name chunk indices) and the
// per-chunk trees. The constructor validates every tree with the format's ValidateLightTree
// (chunks.h: what the decoder checks) and the top-level tree against the chunks (no more leaves
// than chunks, every VPL reached), and throws Error(kBadInput) naming the tree otherwise; it is
// safe on untrusted trees. The trees are referenced, not copied:
// they must outlive the hierarchy.
class InMemoryLightHierarchy final : public LightHierarchy {
 public:
  InMemoryLightHierarchy(const LightTree& top, std::span<const LightTree> chunks);
  LightNodeRef Root() const override { return root_; }
  LightNodeInfo Node(LightNodeRef ref) const override;
  std::uint64_t VplCount() const override { return vpl_count_; }

 private:
  LightNodeRef Canonical(LightNodeRef ref) const;
  const LightTree& top_;
  std::span<const LightTree> chunks_;
  LightNodeRef root_;
  std::uint64_t vpl_count_ = 0;
  std::vector<std::uint64_t> top_vpls_;  // VPLs below each top-level internal node
};

struct PartitionOptions {
  // --device-budget: every submatrix's SubmatrixFootprintBytes must fit it.
  std::uint64_t device_budget = 512ull << 20;
  // Added to the least budget a failure reports: what the caller held back from --device-budget
  // (the smallest sample window shade keeps beside a vertex; view_stage.cpp).
  std::uint64_t held_back_bytes = 0;
  std::uint32_t max_cut_size = kDefaultMaxCutSize;
  // n_max of Algorithm 2: pairs taken from the active list per batch.
  std::uint32_t n_max = 256;
  // INITIALNODES: the cut of each tree at this depth (nodes at the depth, plus leaves above it);
  // the initial pairs are the cross product of the two cuts, which tiles the whole matrix.
  // The light depth counts through the top-level tree into the chunk trees.
  std::uint32_t initial_sample_depth = 2;
  std::uint32_t initial_light_depth = 2;
  // Worker threads for the SPLITNODES of one batch (0: std::thread::hardware_concurrency()).
  std::uint32_t threads = 0;
  // Beyond the paper: SPLITNODES's XOR heuristic splits a sample node only while it holds at
  // least min_split_samples samples, a light node only while it holds at least min_split_vpls
  // VPLs (the budget may still split smaller ones). With many mesh chunks the paper's stopping
  // rule (equal counts) rarely holds until the nodes are tiny, and the submatrices outgrow the
  // graph's 2^19 (measured: 88 048 submatrices for 68 chunks, > 524 288 for 272, bench-prep.md).
  // 1 = the paper's rule exactly.
  std::uint32_t min_split_samples = 1;
  std::uint32_t min_split_vpls = 1;
  // The most submatrices a partition may give (the graph's 19-bit id); tests lower it.
  std::uint32_t max_submatrices = kMaxSubmatrices;
};

// What PartitionMatrix throws where the submatrices pass options.max_submatrices: a resource
// limit (exit 5) that PartitionMatrixRaisingFloors answers by raising the split floors.
class PartitionOverflow : public Error {
 public:
  explicit PartitionOverflow(const std::string& message) : Error(ExitCode::kResourceLimit, message) {}
};

// One submatrix: the samples [sample_first, sample_first + sample_count) of the sample tree's
// node `sample_node` against the VPLs below `light`. Bit c of potential_mesh_chunks is set
// when a shadow ray of the submatrix may hit mesh chunk c (the shaft between the two nodes'
// boxes overlaps the chunk's box).
struct Submatrix {
  std::uint32_t sample_node = 0;
  std::uint32_t sample_first = 0;
  std::uint32_t sample_count = 0;
  LightNodeRef light;
  std::uint64_t light_leaf_count = 0;  // VPLs below `light` (its subtree has leaf_count - 1 internal nodes)
  std::uint64_t footprint_bytes = 0;   // SubmatrixFootprintBytes of the pair
  std::vector<std::uint64_t> potential_mesh_chunks;  // ceil(chunks / 64) words
};

struct PartitionStats {
  std::uint64_t pairs_processed = 0;  // SPLITNODES calls
  // Of them, results a raised attempt took from the earlier attempts (PartitionMatrixRaisingFloors)
  std::uint64_t reused_splits = 0;
  std::uint64_t batches = 0;
  std::uint64_t initial_pairs = 0;
  std::uint64_t budget_splits = 0;  // equal counts, but split to fit the budget
  std::uint64_t leaf_outputs = 0;   // output because neither side could be split
  std::uint64_t shafts = 0;
  std::uint64_t max_footprint_bytes = 0;
};

struct PartitionResult {
  std::vector<Submatrix> submatrices;
  PartitionStats stats;
};

// COMPUTEPOTENTIALMESHCHUNK: the bit array over mesh chunks whose boxes the shaft overlaps,
// found by traversing the top-level HLBVH (`top_level`, node 0 the root; leaf ranges are
// chunk indices) and pruning every subtree whose box is outside the shaft. An empty
// `top_level` tests every chunk. Preconditions: `top_level` passed ValidateTopLevelBvh.
// `bits` is resized to ceil(chunk_bounds.size() / 64) words.
void ComputePotentialMeshChunk(const Shaft& shaft, std::span<const Bounds3> chunk_bounds,
                               std::span<const layout::BvhNode> top_level, std::vector<std::uint64_t>& bits);

// Checks that `top_level` is a tree over chunk indices < chunk_count (internal references in
// range and each node reached once; leaf ranges in range). Throws Error(kBadInput) naming the
// node otherwise. Safe on untrusted input.
void ValidateTopLevelBvh(std::span<const layout::BvhNode> top_level, std::size_t chunk_count);

// PARTITIONMATRIX: SIMULTANEOUSTRAVERSAL of the sample tree and the light hierarchy from the
// INITIALNODES pairs, n_max pairs per batch, each pair through SPLITNODES: the four shafts
// (children of the sample node vs the light node; children of the light node vs the sample
// node), their potential mesh chunks, c0 = BITCOUNT(b_i0 ^ b_i1) for the sample split and
// c1 = BITCOUNT(b_j0 ^ b_j1) for the light split; the side with the larger count is split,
// and a pair with c0 == c1 is OUTPUT as a submatrix. A side that is a leaf cannot be split
// (its count is taken as 0, so the pair is output when the other side's count is 0 too).
// Beyond the paper: a pair whose footprint exceeds the device budget is split even when the
// counts are equal, on the side whose larger child has the smaller footprint.
// Termination: every split strictly decreases the sample count or the VPL count of a pair;
// degenerate boxes (coincident samples or VPLs, flat scenes) give identical children shafts and
// so equal counts. The submatrices partition the matrix: every (sample, VPL) pair lies in
// exactly one. Output order is deterministic (independent of the thread count).
// Throws Error(kResourceLimit) when a pair of leaves does not fit the budget ("raise
// --device-budget to at least N"), PartitionOverflow when the submatrices exceed
// options.max_submatrices, and Error(kBadInput) from ValidateTopLevelBvh.
PartitionResult PartitionMatrix(const SampleTree& samples, const LightHierarchy& lights,
                                std::span<const Bounds3> chunk_bounds,
                                std::span<const layout::BvhNode> top_level, const PartitionOptions& options);

// PARTITIONMATRIX at split floors that grow with the matrix: with `raise_floors`, where the
// submatrices pass kFloorRaiseTarget (or options.max_submatrices, if lower) it partitions again
// with both floors doubled, up to kMaxFloorRaises times, the last time against
// options.max_submatrices itself. The floors the user did not choose (1,024 each) split a
// 512x512 view against 30 M VPLs into more than 2^19 submatrices, which used to end a 28-minute
// prep with exit 5; at 4,096 each it fits the ids with 523,824 submatrices and 45 M graph
// vertices, a graph that `plan` would need gigabytes for, hence the target a quarter of the ids
// (docs/bench-prep.md). Without `raise_floors` (floors the user gave) the overflow is thrown as
// PartitionMatrix does.
inline constexpr std::uint32_t kMaxFloorRaises = 12;
inline constexpr std::uint32_t kFloorRaiseTarget = kMaxSubmatrices / 4;
struct FloorRaisedPartition {
  PartitionResult partition;
  std::uint32_t min_split_samples = 0, min_split_vpls = 0;  // the floors of `partition`
  std::uint32_t raises = 0;                                 // how many doublings it took
};
FloorRaisedPartition PartitionMatrixRaisingFloors(const SampleTree& samples, const LightHierarchy& lights,
                                                  std::span<const Bounds3> chunk_bounds,
                                                  std::span<const layout::BvhNode> top_level,
                                                  PartitionOptions options, bool raise_floors);

}  // namespace ooc::prep
