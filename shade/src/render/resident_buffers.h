// The per-view device buffers that stay resident for a whole render; their bytes are the reserve.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "ooc/format/view_chunk.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/vulkan_context.h"

namespace ooc::shade::detail {

// What every vertex's kernels and RESOLVE read or write, allocated before the scheduler starts:
// the samples, the materials, the per-sample accumulators (cleared), the pixel -> samples index
// RESOLVE gathers through, the framebuffer and, with recomputed cuts, the one scratch the cut of
// the vertex being visited is rebuilt in. The scheduler holds their bytes back from the budget
// (the reserve), so its blocks and states never compete with them.
struct ResidentBuffers {
  std::unique_ptr<Uploader> uploader;  // lives as long as the buffers it filled
  Buffer samples, materials, accum;
  Buffer pixel_offsets, pixel_samples;  // per pixel: its first sample in pixel_samples, then sample ids
  Buffer framebuffer;                   // RGB floats per pixel
  Buffer cut_scratch;                   // empty unless `recompute`
  Buffer texture_color;                 // the samples' texture colours; empty unless `textures`
};

// Allocates the buffers against `budget` for windows of at most `sample_capacity` samples over
// at most `pixel_capacity` pixels (each Buffer throws kResourceLimit naming itself when it does
// not fit) and uploads the materials. `cut_scratch_bytes`: the largest pass's cut entries (used
// only with `recompute`). `textures`: a texture colour buffer too (the view must have them).
ResidentBuffers AllocateResidentBuffers(const VulkanContext& context, DeviceBudget& budget,
                                        std::uint64_t sample_capacity, std::uint64_t pixel_capacity,
                                        std::span<const layout::Material> materials, bool recompute,
                                        std::uint64_t cut_scratch_bytes, bool textures);

// Uploads the window of `count` samples from `first` (their texture colours where the buffers
// have them) and its pixel index, and clears the accumulators. `pixels`: the window's distinct
// pixels ascending, RESOLVE's pixel k being pixels[k]; empty: every pixel of the view (then the
// window must be the whole view).
void LoadWindow(const VulkanContext& context, ResidentBuffers& r, const ViewChunk& view, std::uint32_t first,
                std::uint32_t count, std::span<const std::uint32_t> pixels);

}  // namespace ooc::shade::detail
