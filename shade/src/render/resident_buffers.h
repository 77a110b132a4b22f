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

// Allocates the buffers against `budget` (each Buffer throws kResourceLimit naming itself when
// it does not fit), uploads the samples, materials and pixel index, and clears the accumulators.
// `cut_scratch_bytes`: the largest pass's cut entries (used only with `recompute`). `textures`:
// also upload the view's texture colours (precondition: the view has them).
ResidentBuffers UploadResidentBuffers(const VulkanContext& context, DeviceBudget& budget,
                                      const ViewChunk& view, std::span<const layout::Material> materials,
                                      bool recompute, std::uint64_t cut_scratch_bytes, bool textures);

}  // namespace ooc::shade::detail
