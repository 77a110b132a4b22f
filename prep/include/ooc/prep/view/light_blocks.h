// The light half of PACKCHUNKINTOBLOCK (the paper's "Out-of-core Data Preparation"): "lights in
// one submatrix are from a subtree of one light hierarchy. Thus, we pack each light subtree into
// one block and further use the light subtree to compute lightcuts in shading."
#pragma once

#include <cstdint>
#include <span>

#include "ooc/format/chunks.h"
#include "ooc/prep/view/partition.h"

namespace ooc::prep {

// Copies the subtree of the two-level light hierarchy (top-level tree over chunks + the chunk
// trees) below `root` into one standalone LightTree, the payload of a light block.
//
// Lightcuts needs a representative VPL per cluster chosen with probability proportional to its
// power [Walter 2005]. The layout has no field for it, so the copy orders each node's two
// children so that child 0 holds the representative: the children swap with probability
// E1 / (E0 + E1) (luminance of their energies, drawn from a hash of `seed` and the node). Since
// leaves are stored in tree order, a node's first leaf (node_index[2k + 1]) is then its
// representative, chosen recursively with probability E_leaf / E_node. Energies, cones, bounds
// and leaf counts are copied unchanged, and so is leaf_bounce when every chunk tree the
// subtree enters has it (otherwise the block has none).
// Preconditions: the trees passed InMemoryLightHierarchy's validation; root is a node of it.
LightTree ExtractLightBlock(const LightTree& top, std::span<const LightTree> chunks, LightNodeRef root,
                            std::uint64_t seed);

// The same over chunk trees read through a LightChunkSource (e.g. LightChunkCache): the result
// is identical; at most one chunk tree is held by the copy at a time (the cache may hold more).
// Errors of the source propagate.
class LightChunkSource;
LightTree ExtractLightBlock(const LightTree& top, const LightChunkSource& chunks, LightNodeRef root,
                            std::uint64_t seed);

}  // namespace ooc::prep
