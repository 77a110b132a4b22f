// The light blocks of PACKCHUNKINTOBLOCK: a submatrix's light subtree copied out of the
// two-level hierarchy (light_blocks.h).
#include "ooc/prep/view/light_blocks.h"

#include <vector>

#include "ooc/format/error.h"
#include "ooc/prep/lights/vpl_generation.h"
#include "ooc/prep/view/light_chunk_cache.h"

namespace ooc::prep {
namespace {

using layout::kInvalidIndex;
using layout::kLightLeafBit;

double Hash01(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = seed ^ (a * 0x9E3779B97F4A7C15ull) ^ (b * 0xC2B2AE3D27D4EB4Full + 0x165667B19E3779F9ull);
  x ^= x >> 33;
  x *= 0xFF51AFD7ED558CCDull;
  x ^= x >> 33;
  x *= 0xC4CEB9FE1A85EC53ull;
  x ^= x >> 33;
  return double(x >> 11) * (1.0 / 9007199254740992.0);
}

class Extractor {
 public:
  Extractor(const LightTree& top, const LightChunkSource& chunks, std::uint64_t seed)
      : top_(top), chunks_(chunks), seed_(seed) {}

  LightTree Run(LightNodeRef root) {
    const std::uint32_t ref = Copy(Canonical(root), kInvalidIndex, nullptr);
    out_.root = ref;
    // node_index: leaves first, then internal nodes (layout.h).
    const std::size_t leaves = out_.leaf_energy.size() / 3, internals = out_.node_energy.size() / 3;
    out_.node_index.assign(2 * (leaves + internals), 0);
    for (std::size_t i = 0; i < leaves; ++i) {
      out_.node_index[2 * i] = leaf_parent_[i];
      out_.node_index[2 * i + 1] = std::uint32_t(i);
    }
    for (std::size_t j = 0; j < internals; ++j) {
      out_.node_index[2 * (leaves + j)] = node_parent_[j];
      out_.node_index[2 * (leaves + j) + 1] = node_first_[j];
    }
    if (bounce_missing_) out_.leaf_bounce.clear();
    return std::move(out_);
  }

 private:
  // A top-level leaf names a chunk: continue at that chunk tree's root.
  LightNodeRef Canonical(LightNodeRef r) const {
    if (r.chunk == kTopLevelChunk && r.node == kInvalidIndex) r.node = top_.root;
    if (r.chunk == kTopLevelChunk && (r.node & kLightLeafBit)) {
      const std::uint32_t c = r.node & ~kLightLeafBit;
      return {c, chunks_.ChunkRoot(c)};
    }
    return r;
  }

  // `chunk` is the tree of r.chunk when the caller holds it (null at the top level or when
  // r is the root of a chunk not loaded yet).
  double Luminance(LightNodeRef r, const LightTree* chunk) const {
    std::shared_ptr<const LightTree> held;
    const LightTree* t = &top_;
    if (r.chunk != kTopLevelChunk) {
      if (!chunk) held = chunks_.Chunk(r.chunk), chunk = held.get();
      t = chunk;
    }
    const float* e = (r.node & kLightLeafBit) ? &t->leaf_energy[3 * (r.node & ~kLightLeafBit)]
                                              : &t->node_energy[3 * r.node];
    return prep::Luminance(e);
  }

  // Copies the subtree at r (canonical) and returns its child reference in the output tree.
  // `chunk` is r.chunk's tree while the copy is inside a chunk: a chunk is fetched from the
  // source once, where the copy enters it, and released when its subtree is done, so one
  // chunk tree is held at a time.
  std::uint32_t Copy(LightNodeRef r, std::uint32_t parent, const LightTree* chunk) {
    std::shared_ptr<const LightTree> held;
    if (r.chunk != kTopLevelChunk && !chunk) held = chunks_.Chunk(r.chunk), chunk = held.get();
    const LightTree& t = r.chunk == kTopLevelChunk ? top_ : *chunk;
    if (r.node & kLightLeafBit) {
      OOC_CHECK(r.chunk != kTopLevelChunk);
      const std::uint32_t i = r.node & ~kLightLeafBit;
      const std::uint32_t leaf = std::uint32_t(out_.leaf_energy.size() / 3);
      for (int k = 0; k < 3; ++k) {
        out_.leaf_energy.push_back(t.leaf_energy[3 * i + k]);
        out_.leaf_position.push_back(t.leaf_position[3 * i + k]);
        out_.leaf_normal.push_back(t.leaf_normal[3 * i + k]);
      }
      // The bounce goes along with the leaf; one chunk without bounces (an archive written
      // before format 1.2 has none) leaves the whole block without them.
      if (t.has_leaf_bounce()) {
        out_.leaf_bounce.push_back(t.leaf_bounce[i]);
      } else {
        out_.leaf_bounce.push_back(0);
        bounce_missing_ = true;
      }
      leaf_parent_.push_back(parent);
      return kLightLeafBit | leaf;
    }
    const std::uint32_t j = r.node;
    const std::uint32_t me = std::uint32_t(out_.node_energy.size() / 3);  // pre-order index
    for (int k = 0; k < 3; ++k) out_.node_energy.push_back(t.node_energy[3 * j + k]);
    for (int k = 0; k < 4; ++k) out_.node_cone.push_back(t.node_cone[4 * j + k]);
    for (int k = 0; k < 6; ++k) out_.node_bounds.push_back(t.node_bounds[6 * j + k]);
    out_.node_children.push_back(0);
    out_.node_children.push_back(0);
    out_.node_leaf_count.push_back(0);
    node_parent_.push_back(parent);
    node_first_.push_back(0);
    LightNodeRef c0{r.chunk, t.node_children[2 * j]}, c1{r.chunk, t.node_children[2 * j + 1]};
    c0 = Canonical(c0);
    c1 = Canonical(c1);
    // Walter's representative: child k with probability E_k / (E0 + E1).
    // A child in the same chunk shares its tree; a top-level child may enter another chunk.
    const LightTree* within = r.chunk == kTopLevelChunk ? nullptr : chunk;
    const double e0 = Luminance(c0, c0.chunk == r.chunk ? within : nullptr);
    const double e1 = Luminance(c1, c1.chunk == r.chunk ? within : nullptr);
    if (e0 + e1 > 0 && Hash01(seed_, r.chunk, j) * (e0 + e1) >= e0) std::swap(c0, c1);
    const std::uint32_t first = std::uint32_t(out_.leaf_energy.size() / 3);
    const std::uint32_t a = Copy(c0, me, c0.chunk == r.chunk ? within : nullptr);
    const std::uint32_t b = Copy(c1, me, c1.chunk == r.chunk ? within : nullptr);
    out_.node_children[2 * me] = a;
    out_.node_children[2 * me + 1] = b;
    out_.node_leaf_count[me] = std::uint32_t(out_.leaf_energy.size() / 3) - first;
    node_first_[me] = first;
    return me;
  }

  const LightTree& top_;
  const LightChunkSource& chunks_;
  std::uint64_t seed_;
  LightTree out_;
  std::vector<std::uint32_t> leaf_parent_, node_parent_, node_first_;
  bool bounce_missing_ = false;
};

}  // namespace

LightTree ExtractLightBlock(const LightTree& top, const LightChunkSource& chunks, LightNodeRef root,
                            std::uint64_t seed) {
  return Extractor(top, chunks, seed).Run(root);
}

LightTree ExtractLightBlock(const LightTree& top, std::span<const LightTree> chunks, LightNodeRef root,
                            std::uint64_t seed) {
  return ExtractLightBlock(top, SpanLightChunkSource(chunks), root, seed);
}

}  // namespace ooc::prep
