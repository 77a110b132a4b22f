// The device-memory model of one submatrix (PARTITIONMATRIX in the paper's "Out-of-core Data
// Preparation": "so that each submatrix can be loaded into the device memory all at once"),
// shared by prep and shade.
//
// ooc-prep's PartitionMatrix keeps splitting a (sample node, light node) pair until this number
// fits --device-budget. It models the submatrix's light block plus a per-sample state sized for
// the widest format (every sample with a full cut of 4 B references and 4 B flags). ooc-shade's
// own state is smaller (vulkan_shading_backend.h: PassStateBytes, 2 or 4 B per entry and at most
// min(light block leaves, max cut) entries per sample; CutBitsStateBytes for recomputed cuts;
// the samples themselves sit in one shared buffer), 4-16x on the benchmark scenes, and shade
// checks the budget with its own sizes (the largest vertex, the travel path) before it renders.
// So this is prep's conservative bound, kept as is so archives stay byte-identical.
//
//   light subtree  = leaves x 36 B (energy, position, normal)
//                  + internal nodes x 64 B (energy, cone, bounds, children, leaf count)
//                  + (leaves + internal nodes) x 8 B (node index)   [the paper's sizes]
//   per sample     = 48 B (layout::SurfaceSample)
//                  + max_cut_size x (4 B light reference + 4 B occlusion/flag word)
//                  + 12 B accumulated RGB radiance
#pragma once

#include <cstdint>

namespace ooc {

// Upper bound on the lightcut size per sample that shade's per-sample state is sized for
// (`ooc-prep build --max-cut`), and the largest the shading kernels take.
inline constexpr std::uint32_t kDefaultMaxCutSize = 64;
inline constexpr std::uint32_t kMaxCutSizeLimit = 256;

inline constexpr std::uint64_t kFootprintSampleBytes = 48;       // layout::SurfaceSample
inline constexpr std::uint64_t kFootprintCutEntryBytes = 4 + 4;  // light ref + occlusion/flag
inline constexpr std::uint64_t kFootprintRadianceBytes = 12;     // RGB float accumulator

// Bytes of the light subtree alone (36 per leaf + 64 per internal node + 8 per node).
// Saturates at UINT64_MAX instead of wrapping; safe on any input.
std::uint64_t LightSubtreeBytes(std::uint64_t light_leaf_count, std::uint64_t light_internal_count);

// Bytes of per-sample state for `sample_count` samples (48 + max_cut_size x 8 + 12 each).
// Saturates at UINT64_MAX; safe on any input.
std::uint64_t SampleStateBytes(std::uint64_t sample_count, std::uint32_t max_cut_size);

// The device bytes prep budgets one submatrix at: LightSubtreeBytes + SampleStateBytes (see the
// file comment for what shade holds instead). Saturates at UINT64_MAX; safe on any input.
std::uint64_t SubmatrixFootprintBytes(std::uint64_t sample_count, std::uint64_t light_leaf_count,
                                      std::uint64_t light_internal_count,
                                      std::uint32_t max_cut_size = kDefaultMaxCutSize);

}  // namespace ooc
