// PARTITIONMATRIX (Algorithm 2 of the paper): SIMULTANEOUSTRAVERSAL, SPLITNODES,
// COMPUTEPOTENTIALMESHCHUNK and BITCOUNT, plus the rule that every submatrix fits the device
// budget.
#include "ooc/prep/view/partition.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <exception>
#include <limits>
#include <string>
#include <thread>
#include <unordered_map>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/view/light_chunk_cache.h"

namespace ooc::prep {
namespace {

constexpr std::uint32_t kLeafBit = layout::kLightLeafBit;

// The top-level tree's checks beyond the format's (ValidateLightTree, which the light chunks
// pass on their own): its leaves name light chunks, so there are at most as many leaves as
// chunks, and together they reach all vpl_count VPLs, or some would never be shaded. Returns
// the VPLs below each top-level internal node.
std::vector<std::uint64_t> ValidateTopLevelTree(const LightTree& top,
                                                const std::vector<std::uint64_t>& chunk_vpls,
                                                std::uint64_t vpl_count) {
  ValidateLightTree(top, "top-level light tree");
  const std::uint32_t n = top.leaf_count(), m = top.internal_count();
  if (n > chunk_vpls.size())
    ThrowBadInput("top-level light tree has " + std::to_string(n) + " leaves for " +
                  std::to_string(chunk_vpls.size()) + " light chunks");
  // The leaves are in tree order (ValidateLightTree), so internal node j holds the chunks
  // [first leaf, first leaf + node_leaf_count) and its VPLs are a difference of prefix sums.
  std::vector<std::uint64_t> before(std::size_t(n) + 1, 0);
  for (std::uint32_t i = 0; i < n; ++i) before[i + 1] = before[i] + chunk_vpls[i];
  if (before[n] != vpl_count)
    ThrowBadInput("top-level light tree reaches " + std::to_string(before[n]) + " of " +
                  std::to_string(vpl_count) + " VPLs");
  std::vector<std::uint64_t> top_vpls(m);
  for (std::uint32_t j = 0; j < m; ++j) {
    const std::uint32_t first = top.node_index[2 * (std::size_t(n) + j) + 1];
    top_vpls[j] = before[first + top.node_leaf_count[j]] - before[first];
  }
  return top_vpls;
}

void LoadBounds(const float* six, Bounds3& b) {
  for (int k = 0; k < 3; ++k) b.lo[k] = six[k], b.hi[k] = six[3 + k];
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The in-memory two-level light hierarchy.

InMemoryLightHierarchy::InMemoryLightHierarchy(const LightTree& top, std::span<const LightTree> chunks)
    : top_(top), chunks_(chunks) {
  std::vector<std::uint64_t> chunk_vpls(chunks.size());
  for (std::size_t c = 0; c < chunks.size(); ++c) {
    ValidateLightTree(chunks[c], "light chunk " + std::to_string(c));
    chunk_vpls[c] = chunks[c].leaf_count();
  }
  for (std::size_t c = 0; c < chunks.size(); ++c) vpl_count_ += chunk_vpls[c];
  top_vpls_ = ValidateTopLevelTree(top, chunk_vpls, vpl_count_);
  if (top.root == layout::kInvalidIndex) return;
  for (std::size_t c = 0; c < chunks.size(); ++c)
    if (chunks[c].root == layout::kInvalidIndex)
      ThrowBadInput("light chunk " + std::to_string(c) + " has no VPLs");
  root_ = Canonical({kTopLevelChunk, top.root});
}

LightNodeRef InMemoryLightHierarchy::Canonical(LightNodeRef ref) const {
  if (ref.chunk == kTopLevelChunk && (ref.node & kLeafBit)) {
    const std::uint32_t chunk = ref.node & ~kLeafBit;
    return {chunk, chunks_[chunk].root};
  }
  return ref;
}

namespace {

// The LightNodeInfo of `ref` (canonical) in `tree`; children are canonicalised by `canonical`.
template <typename CanonicalFn>
LightNodeInfo NodeInfoOf(const LightTree& tree, LightNodeRef ref, const std::vector<std::uint64_t>& top_vpls,
                         const CanonicalFn& canonical) {
  LightNodeInfo info;
  const bool top = ref.chunk == kTopLevelChunk;
  if (ref.node & kLeafBit) {
    const std::uint32_t leaf = ref.node & ~kLeafBit;
    OOC_CHECK(!top && leaf < tree.leaf_count());
    info.bounds.Extend(&tree.leaf_position[3 * leaf]);
    for (int k = 0; k < 3; ++k) {
      info.cone[k] = tree.leaf_normal[3 * leaf + k];
      info.energy[k] = tree.leaf_energy[3 * leaf + k];
    }
    info.cone[3] = 1;
    info.leaf_count = 1;
    info.is_leaf = true;
    return info;
  }
  const std::uint32_t i = ref.node;
  OOC_CHECK(i < tree.internal_count());
  LoadBounds(&tree.node_bounds[6 * i], info.bounds);
  for (int k = 0; k < 4; ++k) info.cone[k] = tree.node_cone[4 * i + k];
  for (int k = 0; k < 3; ++k) info.energy[k] = tree.node_energy[3 * i + k];
  info.leaf_count = top ? top_vpls[i] : tree.node_leaf_count[i];
  info.is_leaf = false;
  for (int k = 0; k < 2; ++k) info.child[k] = canonical({ref.chunk, tree.node_children[2 * i + k]});
  return info;
}

}  // namespace

LightNodeInfo InMemoryLightHierarchy::Node(LightNodeRef ref) const {
  ref = Canonical(ref);
  const bool top = ref.chunk == kTopLevelChunk;
  OOC_CHECK(top || ref.chunk < chunks_.size());
  const LightTree& tree = top ? top_ : chunks_[ref.chunk];
  return NodeInfoOf(tree, ref, top_vpls_, [this](LightNodeRef r) { return Canonical(r); });
}

// ---------------------------------------------------------------------------------------------
// The streamed two-level light hierarchy (light_chunk_cache.h): chunk trees come from a source.

StreamedLightHierarchy::StreamedLightHierarchy(const LightTree& top, const LightChunkSource& chunks)
    : top_(top), chunks_(chunks) {
  const std::size_t n = chunks.chunk_count();
  std::vector<std::uint64_t> chunk_vpls(n);
  for (std::size_t c = 0; c < n; ++c) {
    chunk_vpls[c] = chunks.ChunkVpls(std::uint32_t(c));
    if (chunk_vpls[c] == 0 || chunks.ChunkRoot(std::uint32_t(c)) == layout::kInvalidIndex)
      ThrowBadInput("light chunk " + std::to_string(c) + " has no VPLs");
    vpl_count_ += chunk_vpls[c];
  }
  top_vpls_ = ValidateTopLevelTree(top, chunk_vpls, vpl_count_);
  if (top.root == layout::kInvalidIndex) return;
  root_ = Canonical({kTopLevelChunk, top.root});
}

LightNodeRef StreamedLightHierarchy::Canonical(LightNodeRef ref) const {
  if (ref.chunk == kTopLevelChunk && (ref.node & kLeafBit)) {
    const std::uint32_t chunk = ref.node & ~kLeafBit;
    return {chunk, chunks_.ChunkRoot(chunk)};
  }
  return ref;
}

LightNodeInfo StreamedLightHierarchy::Node(LightNodeRef ref) const {
  ref = Canonical(ref);
  auto canonical = [this](LightNodeRef r) { return Canonical(r); };
  if (ref.chunk == kTopLevelChunk) return NodeInfoOf(top_, ref, top_vpls_, canonical);
  OOC_CHECK(ref.chunk < chunks_.chunk_count());
  const std::shared_ptr<const LightTree> tree = chunks_.Chunk(ref.chunk);  // pinned for this call
  return NodeInfoOf(*tree, ref, top_vpls_, canonical);
}

// ---------------------------------------------------------------------------------------------
// COMPUTEPOTENTIALMESHCHUNK

void ValidateTopLevelBvh(std::span<const layout::BvhNode> top_level, std::size_t chunk_count) {
  if (top_level.empty()) return;
  std::vector<char> seen(top_level.size(), 0), covered(chunk_count, 0);
  std::vector<std::uint32_t> stack = {0};
  seen[0] = 1;
  while (!stack.empty()) {
    const std::uint32_t index = stack.back();
    stack.pop_back();
    const layout::BvhNode& node = top_level[index];
    for (int k = 0; k < 2; ++k) {
      const std::string where =
          "top-level HLBVH node " + std::to_string(index) + " child " + std::to_string(k);
      if (node.count[k] == 0) {
        if (node.child[k] == layout::kInvalidIndex) continue;
        if (node.child[k] >= top_level.size()) ThrowBadInput(where + ": node index out of range");
        if (seen[node.child[k]]++) ThrowBadInput(where + ": node reached twice");
        stack.push_back(node.child[k]);
      } else {
        if (std::uint64_t(node.child[k]) + node.count[k] > chunk_count)
          ThrowBadInput(where + ": chunk range out of range");
        for (std::uint32_t c = node.child[k]; c < node.child[k] + node.count[k]; ++c) covered[c] = 1;
      }
    }
  }
  for (std::size_t c = 0; c < chunk_count; ++c)
    if (!covered[c]) ThrowBadInput("top-level HLBVH does not reach mesh chunk " + std::to_string(c));
}

void ComputePotentialMeshChunk(const Shaft& shaft, std::span<const Bounds3> chunk_bounds,
                               std::span<const layout::BvhNode> top_level, std::vector<std::uint64_t>& bits) {
  bits.assign((chunk_bounds.size() + 63) / 64, 0);
  auto test_chunk = [&](std::uint32_t c) {
    if (ShaftOverlapsBox(shaft, chunk_bounds[c])) bits[c >> 6] |= std::uint64_t(1) << (c & 63);
  };
  if (top_level.empty()) {
    for (std::uint32_t c = 0; c < chunk_bounds.size(); ++c) test_chunk(c);
    return;
  }
  std::uint32_t stack[64];
  std::vector<std::uint32_t> overflow;  // only for a degenerate (very deep) HLBVH
  int top = 0;
  stack[top++] = 0;
  while (top > 0 || !overflow.empty()) {
    std::uint32_t index;
    if (!overflow.empty())
      index = overflow.back(), overflow.pop_back();
    else
      index = stack[--top];
    const layout::BvhNode& node = top_level[index];
    for (int k = 0; k < 2; ++k) {
      if (node.count[k] == 0 && node.child[k] == layout::kInvalidIndex) continue;
      Bounds3 box;
      const float* lo = k == 0 ? node.lo0 : node.lo1;
      const float* hi = k == 0 ? node.hi0 : node.hi1;
      for (int a = 0; a < 3; ++a) box.lo[a] = lo[a], box.hi[a] = hi[a];
      if (!ShaftOverlapsBox(shaft, box)) continue;
      if (node.count[k] > 0) {
        for (std::uint32_t c = node.child[k]; c < node.child[k] + node.count[k]; ++c) test_chunk(c);
      } else if (top < 64) {
        stack[top++] = node.child[k];
      } else {
        overflow.push_back(node.child[k]);
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// SIMULTANEOUSTRAVERSAL

namespace {

struct Pair {
  std::uint32_t sample;
  LightNodeRef light;
};

enum class Decision { kOutput, kSplitSamples, kSplitLights };

struct SplitResult {
  Decision decision = Decision::kOutput;
  Pair children[2];
  Submatrix output;
  bool leaf_output = false, budget_split = false;
  std::uint32_t shafts = 0;
  // What the split floors decided: the result holds under any floors that allow the same
  // splits of these two nodes (SplitMemo).
  std::uint64_t sample_count = 0, light_leaf_count = 0;
  bool samples_splittable = false, lights_splittable = false;
  bool can_split_samples = false, can_split_lights = false;
  bool reused = false;  // taken from the memo
};

// SPLITNODES's results kept from one partition attempt for the next, where the floor raise
// (PartitionMatrixRaisingFloors) partitions again at doubled floors. A pair's result depends on
// the floors only through whether each of its two nodes may be split, so a pair whose nodes are
// splittable or not at the new floors as at the old gets the same result: the raised attempts
// traverse the top of the matrix, where the nodes are far above the floors, from the memo, and
// compute shafts only near the new floors. Kept only for pairs that the next floors leave alone,
// and at most kMaxEntries of them (the memo's memory is not in the host budget; about 300 B an
// entry with a mesh chunk bit array of 1,500 chunks).
class SplitMemo {
 public:
  static constexpr std::size_t kMaxEntries = std::size_t(1) << 18;

  const SplitResult* Find(const Pair& pair, const PartitionOptions& o) const {
    const auto it = map_.find(Key(pair));
    if (it == map_.end()) return nullptr;
    const SplitResult& r = it->second;
    const bool cs = r.samples_splittable && r.sample_count >= o.min_split_samples;
    const bool cl = r.lights_splittable && r.light_leaf_count >= o.min_split_vpls;
    return cs == r.can_split_samples && cl == r.can_split_lights ? &r : nullptr;
  }
  // Keeps `r` if the floors after `o`'s (both doubled) decide its nodes as `o`'s did.
  void Keep(const Pair& pair, const SplitResult& r, const PartitionOptions& o) {
    if (map_.size() >= kMaxEntries) return;
    const bool cs = r.samples_splittable && r.sample_count >= 2ull * o.min_split_samples;
    const bool cl = r.lights_splittable && r.light_leaf_count >= 2ull * o.min_split_vpls;
    if (cs == r.can_split_samples && cl == r.can_split_lights) map_.emplace(Key(pair), r);
  }

 private:
  struct KeyHash {
    std::size_t operator()(const std::pair<std::uint64_t, std::uint32_t>& k) const {
      return std::hash<std::uint64_t>()(k.first * 0x9E3779B97F4A7C15ull ^ k.second);
    }
  };
  static std::pair<std::uint64_t, std::uint32_t> Key(const Pair& p) {
    return {(std::uint64_t(p.light.chunk) << 32) | p.light.node, p.sample};
  }
  std::unordered_map<std::pair<std::uint64_t, std::uint32_t>, SplitResult, KeyHash> map_;
};

class Traversal {
 public:
  Traversal(const SampleTree& samples, const LightHierarchy& lights, std::span<const Bounds3> chunk_bounds,
            std::span<const layout::BvhNode> top_level, const PartitionOptions& options)
      : samples_(samples),
        lights_(lights),
        chunk_bounds_(chunk_bounds),
        top_level_(top_level),
        options_(options) {}

  std::uint64_t Footprint(std::uint64_t sample_count, std::uint64_t vpls) const {
    return SubmatrixFootprintBytes(sample_count, vpls, vpls - 1, options_.max_cut_size);
  }

  // BITCOUNT(COMPUTEPOTENTIALMESHCHUNK(COMPUTEBOUNDINGSHAFT(a0, b0)) xor (... a1, b1)).
  std::uint64_t SplitDifference(const Bounds3& a0, const Bounds3& b0, const Bounds3& a1, const Bounds3& b1,
                                std::vector<std::uint64_t>& bits0, std::vector<std::uint64_t>& bits1) const {
    ComputePotentialMeshChunk(ComputeBoundingShaft(a0, b0), chunk_bounds_, top_level_, bits0);
    ComputePotentialMeshChunk(ComputeBoundingShaft(a1, b1), chunk_bounds_, top_level_, bits1);
    std::uint64_t count = 0;
    for (std::size_t w = 0; w < bits0.size(); ++w) count += std::popcount(bits0[w] ^ bits1[w]);
    return count;
  }

  // SPLITNODES(p_i, l_j).
  SplitResult SplitNodes(const Pair& pair) const {
    SplitResult result;
    const SampleNode& p = samples_.nodes[pair.sample];
    const LightNodeInfo l = lights_.Node(pair.light);
    const bool samples_splittable = !p.IsLeaf(), lights_splittable = !l.is_leaf;
    const bool can_split_samples = samples_splittable && p.count >= options_.min_split_samples;
    const bool can_split_lights = lights_splittable && l.leaf_count >= options_.min_split_vpls;
    const std::uint64_t footprint = Footprint(p.count, l.leaf_count);
    result.sample_count = p.count;
    result.light_leaf_count = l.leaf_count;
    result.samples_splittable = samples_splittable;
    result.lights_splittable = lights_splittable;
    result.can_split_samples = can_split_samples;
    result.can_split_lights = can_split_lights;
    std::vector<std::uint64_t> bits0, bits1;
    std::uint64_t c0 = 0, c1 = 0;
    LightNodeInfo l0, l1;
    if (can_split_samples) {
      const Bounds3& p0 = samples_.nodes[p.child[0]].bounds;
      const Bounds3& p1 = samples_.nodes[p.child[1]].bounds;
      c0 = SplitDifference(p0, l.bounds, p1, l.bounds, bits0, bits1);
      result.shafts += 2;
    }
    if (can_split_lights) {
      l0 = lights_.Node(l.child[0]);
      l1 = lights_.Node(l.child[1]);
      c1 = SplitDifference(p.bounds, l0.bounds, p.bounds, l1.bounds, bits0, bits1);
      result.shafts += 2;
    }
    Decision decision = c0 == c1  ? Decision::kOutput
                        : c0 > c1 ? Decision::kSplitSamples
                                  : Decision::kSplitLights;
    if (decision == Decision::kOutput && footprint > options_.device_budget) {
      if (!samples_splittable && !lights_splittable)
        ThrowResourceLimit("a submatrix of " + std::to_string(p.count) + " samples x " +
                           std::to_string(l.leaf_count) + " VPLs cannot be split further and needs " +
                           std::to_string(footprint) +
                           " bytes of device memory: raise --device-budget to at least " +
                           std::to_string(footprint + options_.held_back_bytes));
      // Split the side that shrinks the footprint more (compare the larger child of each split).
      constexpr std::uint64_t kNone = std::numeric_limits<std::uint64_t>::max();
      if (lights_splittable && !can_split_lights) {
        l0 = lights_.Node(l.child[0]);
        l1 = lights_.Node(l.child[1]);
      }
      const std::uint64_t by_samples =
          samples_splittable ? std::max(Footprint(samples_.nodes[p.child[0]].count, l.leaf_count),
                                        Footprint(samples_.nodes[p.child[1]].count, l.leaf_count))
                             : kNone;
      const std::uint64_t by_lights =
          lights_splittable ? std::max(Footprint(p.count, l0.leaf_count), Footprint(p.count, l1.leaf_count))
                            : kNone;
      decision = by_samples <= by_lights ? Decision::kSplitSamples : Decision::kSplitLights;
      result.budget_split = true;
    }
    result.decision = decision;
    if (decision == Decision::kSplitSamples) {
      result.children[0] = {p.child[0], pair.light};
      result.children[1] = {p.child[1], pair.light};
    } else if (decision == Decision::kSplitLights) {
      result.children[0] = {pair.sample, l.child[0]};
      result.children[1] = {pair.sample, l.child[1]};
    } else {
      // OUTPUT(p_i, l_j): the pair's own shaft bounds every shadow ray of the submatrix.
      result.leaf_output = !samples_splittable && !lights_splittable;
      Submatrix& out = result.output;
      out.sample_node = pair.sample;
      out.sample_first = p.first;
      out.sample_count = p.count;
      out.light = pair.light;
      out.light_leaf_count = l.leaf_count;
      out.footprint_bytes = footprint;
      ComputePotentialMeshChunk(ComputeBoundingShaft(p.bounds, l.bounds), chunk_bounds_, top_level_,
                                out.potential_mesh_chunks);
      result.shafts += 1;
    }
    return result;
  }

  // INITIALNODES: the cut of each tree at the configured depth, crossed.
  std::vector<Pair> InitialNodes() const {
    std::vector<std::uint32_t> sample_cut;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> stack = {{0, 0}};
    while (!stack.empty()) {
      auto [node, depth] = stack.back();
      stack.pop_back();
      const SampleNode& s = samples_.nodes[node];
      if (s.IsLeaf() || depth >= options_.initial_sample_depth) {
        sample_cut.push_back(node);
      } else {
        stack.push_back({s.child[1], depth + 1});
        stack.push_back({s.child[0], depth + 1});
      }
    }
    std::vector<LightNodeRef> light_cut;
    std::vector<std::pair<LightNodeRef, std::uint32_t>> light_stack = {{lights_.Root(), 0}};
    while (!light_stack.empty()) {
      auto [ref, depth] = light_stack.back();
      light_stack.pop_back();
      const LightNodeInfo info = lights_.Node(ref);
      if (info.is_leaf || depth >= options_.initial_light_depth) {
        light_cut.push_back(ref);
      } else {
        light_stack.push_back({info.child[1], depth + 1});
        light_stack.push_back({info.child[0], depth + 1});
      }
    }
    std::vector<Pair> pairs;
    pairs.reserve(sample_cut.size() * light_cut.size());
    for (std::uint32_t s : sample_cut)
      for (const LightNodeRef& l : light_cut) pairs.push_back({s, l});
    return pairs;
  }

 private:
  const SampleTree& samples_;
  const LightHierarchy& lights_;
  std::span<const Bounds3> chunk_bounds_;
  std::span<const layout::BvhNode> top_level_;
  const PartitionOptions& options_;
};

}  // namespace

namespace {

// PARTITIONMATRIX, with SPLITNODES's results taken from and kept in `memo` where one is given.
PartitionResult PartitionMatrixWithMemo(const SampleTree& samples, const LightHierarchy& lights,
                                        std::span<const Bounds3> chunk_bounds,
                                        std::span<const layout::BvhNode> top_level,
                                        const PartitionOptions& options, SplitMemo* memo) {
  OOC_CHECK(options.n_max >= 1);
  ValidateTopLevelBvh(top_level, chunk_bounds.size());
  PartitionResult result;
  if (samples.empty() || lights.VplCount() == 0) return result;
  Traversal traversal(samples, lights, chunk_bounds, top_level, options);

  std::vector<Pair> active_list = traversal.InitialNodes();
  result.stats.initial_pairs = active_list.size();
  const std::uint32_t threads =
      options.threads ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  std::size_t head = 0;  // active_list[head, end) is pending; processed pairs are dropped in bulk
  std::vector<SplitResult> batch_results;
  while (head < active_list.size()) {
    const std::size_t batch = std::min<std::size_t>(options.n_max, active_list.size() - head);
    batch_results.assign(batch, SplitResult{});
    // SPLITNODES of the batch in parallel; results land by index, so the output order does not
    // depend on scheduling.
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    std::atomic<bool> failed{false};
    auto worker = [&]() {
      try {
        for (std::size_t i; !failed.load(std::memory_order_relaxed) && (i = next.fetch_add(1)) < batch;)
          if (const SplitResult* kept = memo ? memo->Find(active_list[head + i], options) : nullptr) {
            batch_results[i] = *kept;
            batch_results[i].reused = true;
          } else
            batch_results[i] = traversal.SplitNodes(active_list[head + i]);
      } catch (...) {
        if (!failed.exchange(true)) failure = std::current_exception();
      }
    };
    const std::uint32_t workers = std::uint32_t(std::min<std::size_t>(threads, batch));
    if (workers <= 1) {
      worker();
    } else {
      std::vector<std::thread> pool;
      for (std::uint32_t t = 0; t < workers; ++t) pool.emplace_back(worker);
      for (auto& t : pool) t.join();
    }
    if (failure) std::rethrow_exception(failure);

    for (std::size_t i = 0; i < batch; ++i) {
      SplitResult& r = batch_results[i];
      if (memo && !r.reused) memo->Keep(active_list[head + i], r, options);
      result.stats.reused_splits += r.reused;
      result.stats.shafts += r.shafts;
      result.stats.budget_splits += r.budget_split;
      if (r.decision == Decision::kOutput) {
        result.stats.leaf_outputs += r.leaf_output;
        result.stats.max_footprint_bytes =
            std::max(result.stats.max_footprint_bytes, r.output.footprint_bytes);
        result.submatrices.push_back(std::move(r.output));
      } else {
        active_list.push_back(r.children[0]);
        active_list.push_back(r.children[1]);
      }
    }
    head += batch;
    // Every pending pair ends in at least one submatrix (it is output or split in two), so the
    // output plus the pending pairs is a lower bound of the final count: past the limit the
    // partition is bound to overflow, and it stops now instead of when the output itself
    // passes the limit. The answer is the same (PartitionMatrixRaisingFloors raises the floors
    // exactly where it did); the failed attempts end sooner, since the breadth-first frontier
    // reaches the limit long before the output does.
    if (result.submatrices.size() + (active_list.size() - head) > options.max_submatrices)
      throw PartitionOverflow(
          "matrix partition needs more than " + std::to_string(options.max_submatrices) +
          " submatrices (the graph's 19-bit submatrix id): raise --min-split-samples (now " +
          std::to_string(options.min_split_samples) + ") or --min-split-vpls (now " +
          std::to_string(options.min_split_vpls) +
          "), the floors below which visibility splits stop, or --device-budget or "
          "--chunk-triangles (fewer, larger mesh chunks)");
    result.stats.pairs_processed += batch;
    ++result.stats.batches;
    if (head > (1u << 16) && head * 2 > active_list.size()) {
      active_list.erase(active_list.begin(), active_list.begin() + std::ptrdiff_t(head));
      head = 0;
    }
  }
  LogDebug("PartitionMatrix: " + std::to_string(result.submatrices.size()) + " submatrices, " +
           std::to_string(result.stats.pairs_processed) + " pairs in " +
           std::to_string(result.stats.batches) + " batches");
  return result;
}

}  // namespace

PartitionResult PartitionMatrix(const SampleTree& samples, const LightHierarchy& lights,
                                std::span<const Bounds3> chunk_bounds,
                                std::span<const layout::BvhNode> top_level, const PartitionOptions& options) {
  return PartitionMatrixWithMemo(samples, lights, chunk_bounds, top_level, options, nullptr);
}

FloorRaisedPartition PartitionMatrixRaisingFloors(const SampleTree& samples, const LightHierarchy& lights,
                                                  std::span<const Bounds3> chunk_bounds,
                                                  std::span<const layout::BvhNode> top_level,
                                                  PartitionOptions options, bool raise_floors) {
  const std::uint32_t limit = options.max_submatrices;
  SplitMemo memo;
  for (std::uint32_t raises = 0;; ++raises) {
    if (raise_floors)
      options.max_submatrices = raises == kMaxFloorRaises ? limit : std::min(limit, kFloorRaiseTarget);
    try {
      return {PartitionMatrixWithMemo(samples, lights, chunk_bounds, top_level, options,
                                      raise_floors ? &memo : nullptr),
              options.min_split_samples, options.min_split_vpls, raises};
    } catch (const PartitionOverflow& e) {
      if (!raise_floors) throw;
      if (raises == kMaxFloorRaises)
        throw PartitionOverflow(std::string(e.what()) + " (after raising the floors " +
                                std::to_string(kMaxFloorRaises) + " times)");
      const auto twice = [](std::uint32_t floor) {
        return floor > (1u << 30) ? floor : std::max<std::uint32_t>(2 * floor, 2);
      };
      LogInfo("partition: more than " + std::to_string(options.max_submatrices) +
              " submatrices at the split floors " + std::to_string(options.min_split_samples) + " samples, " +
              std::to_string(options.min_split_vpls) + " VPLs; again at " +
              std::to_string(twice(options.min_split_samples)) + " and " +
              std::to_string(twice(options.min_split_vpls)) +
              " (--min-split-samples / --min-split-vpls choose them)");
      options.min_split_samples = twice(options.min_split_samples);
      options.min_split_vpls = twice(options.min_split_vpls);
    }
  }
}

}  // namespace ooc::prep
