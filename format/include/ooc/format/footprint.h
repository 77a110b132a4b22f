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
// The default --max-cut for a partition whose light cut starts at `initial_light_depth`
// (PartitionOptions): 64 nodes for each of the four parts the default depth 2 gives every
// sample, and the same 256 nodes per sample where fewer parts start (128 at depth 1, 256 at 0),
// so that starting with fewer parts does not shrink the cut a sample can have.
constexpr std::uint32_t DefaultMaxCutSize(std::uint32_t initial_light_depth) {
  return initial_light_depth >= 2 ? kDefaultMaxCutSize : kDefaultMaxCutSize << (2 - initial_light_depth);
}
static_assert(DefaultMaxCutSize(0) == kMaxCutSizeLimit);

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

// ---------------------------------------------------------------------------------------------
// What ooc-shade allocates on the device, in bytes, shared by shade (which sizes its sample
// windows and checks its budget with these) and prep (which promises a --device-budget with
// them), so the two cannot drift. `slack` is added per buffer (a device's allocation granularity:
// shade passes its device's, prep kPromisedBufferSlack).
//
//   vertex  = light block (payload + slack)
//           + pass state (samples x cut capacity x cut entry bytes + slack)
//           + mesh block (chunk payloads + 48 B per chunk + 4 x slack)
//   window  = samples x (48 B sample + 48 B accumulator + 4 B pixel sample index
//                        [+ 4 B texture colour] [+ cut capacity x 4 B recomputed-cut scratch])
//           + pixels x (4 B pixel offset + 12 B framebuffer) + 4 B
//           + materials x 48 B + kShadeFixedDeviceBytes + one slack per buffer
// A render holds one window's buffers at a time plus the vertices the scheduler keeps.

// The allocation granularity prep assumes of the device shade will run on (a storage buffer's
// alignment; 16-256 B on the devices we know of). A device with a larger one may need more than
// prep promised; shade then still fails up front with exit 5.
inline constexpr std::uint64_t kPromisedBufferSlack = 4096;
// The fewest samples a window holds (unless the view has fewer): prep promises a budget that
// leaves room for at least this window next to the largest vertex.
inline constexpr std::uint64_t kMinWindowSamples = 1024;
// Per-sample and per-pixel bytes of a window's resident buffers.
inline constexpr std::uint64_t kWindowSampleBytes = 48 + 48 + 4;     // SurfaceSample, SampleAccum, index
inline constexpr std::uint64_t kWindowTextureColorBytes = 4;         // RGB9E5 per sample
inline constexpr std::uint64_t kWindowPixelBytes = 4 + 12;           // pixel offset, RGB framebuffer
inline constexpr std::uint64_t kFootprintMaterialBytes = 48;         // layout::Material
inline constexpr std::uint64_t kFootprintMeshChunkRecordBytes = 48;  // shading_layout.glsl
// The shading backend's own buffers (the unbound binding, the work counters), counted as today.
inline constexpr std::uint64_t kShadeFixedDeviceBytes = 2 * 4096;
// The cut entry bytes prep promises a state at (the widest: 4 B references).
inline constexpr std::uint64_t kPromisedCutEntryBytes = 4;

// A light block of `payload_bytes` on the device.
std::uint64_t LightBlockBytesOnDevice(std::uint64_t payload_bytes, std::uint64_t slack);
// A mesh block whose geometry chunks' payloads sum to `chunk_payload_bytes`, `chunk_count` chunks.
std::uint64_t MeshBlockBytesOnDevice(std::uint64_t chunk_payload_bytes, std::uint64_t chunk_count,
                                     std::uint64_t slack);
// A pass state: `cut_capacity` entries of `entry_bytes` per sample.
std::uint64_t CutStateBytesOnDevice(std::uint64_t sample_count, std::uint64_t cut_capacity,
                                    std::uint64_t entry_bytes, std::uint64_t slack);

// The resident buffers of one sample window (see above).
struct WindowShape {
  std::uint64_t samples = 0, pixels = 0, materials = 0;
  bool textures = false;
  std::uint64_t cut_scratch_bytes = 0;  // recomputed cuts: the largest pass's entries (0: none)
};
std::uint64_t WindowReserveBytes(const WindowShape& window, std::uint64_t slack);
// The bytes one more sample adds to a window at most (itself and, at worst, a pixel of its own),
// with `scratch_per_sample` recomputed-cut scratch bytes.
std::uint64_t WindowBytesPerSample(bool textures, std::uint64_t scratch_per_sample);

// What prep aims each vertex at (light block + state + mesh block, as PromisedBudgetBytes counts
// it): this fraction of the device budget, so that the sample windows beside the largest vertex
// keep about the other half (docs/bench-render.md measured 1/2 against the old aim of the whole
// budget less the smallest window). An aim, not a promise: a mesh block of --block-bytes may be
// larger, and prep then keeps the partition that fits the budget.
inline constexpr std::uint64_t kVertexBudgetDivisor = 2;
inline constexpr std::uint64_t VertexBudgetAim(std::uint64_t device_budget) {
  return device_budget / kVertexBudgetDivisor;
}

// What prep promises shade: the device budget a vertex of `vertex_bytes` (light block + state +
// mesh block, at kPromisedBufferSlack) needs with the smallest window of a view of
// `view_samples` samples and `materials` materials.
std::uint64_t PromisedBudgetBytes(std::uint64_t vertex_bytes, std::uint64_t view_samples,
                                  std::uint64_t materials, bool textures);

}  // namespace ooc
