// The per-view device buffers that stay resident for a whole render: allocation, upload, clear.
#include "resident_buffers.h"

#include <algorithm>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {

ResidentBuffers UploadResidentBuffers(const VulkanContext& context, DeviceBudget& budget,
                                      const ViewChunk& view, std::span<const layout::Material> materials,
                                      bool recompute, std::uint64_t cut_scratch_bytes, bool textures) {
  // The samples of each pixel, by a counting sort on the sample's pixel: RESOLVE sums them.
  const std::uint64_t pixels = std::uint64_t(view.width) * view.height;
  std::vector<std::uint32_t> pixel_offsets(pixels + 1, 0), pixel_samples(view.samples.size());
  for (const auto& s : view.samples) ++pixel_offsets[s.pixel + 1];
  for (std::uint64_t p = 0; p < pixels; ++p) pixel_offsets[p + 1] += pixel_offsets[p];
  {
    std::vector<std::uint32_t> fill(pixel_offsets.begin(), pixel_offsets.end() - 1);
    for (std::uint32_t s = 0; s < view.samples.size(); ++s) pixel_samples[fill[view.samples[s].pixel]++] = s;
  }
  ResidentBuffers r;
  r.uploader = std::make_unique<Uploader>(context, budget);
  r.samples = Buffer(context, budget, view.samples.size() * sizeof(layout::SurfaceSample),
                     BufferKind::kStorage, "samples");
  r.materials =
      Buffer(context, budget, materials.size() * sizeof(layout::Material), BufferKind::kStorage, "materials");
  r.accum = Buffer(context, budget, view.samples.size() * sizeof(layout::SampleAccum), BufferKind::kStorage,
                   "sample accumulators");
  r.pixel_offsets = Buffer(context, budget, pixel_offsets.size() * 4, BufferKind::kStorage, "pixel offsets");
  r.pixel_samples = Buffer(context, budget, pixel_samples.size() * 4, BufferKind::kStorage, "pixel samples");
  r.framebuffer = Buffer(context, budget, pixels * 3 * sizeof(float), BufferKind::kStorage, "framebuffer");
  if (recompute)
    r.cut_scratch = Buffer(context, budget, std::max<std::uint64_t>(cut_scratch_bytes, 4),
                           BufferKind::kStorage, "cut scratch");
  r.uploader->Upload(r.samples, 0, std::span<const layout::SurfaceSample>(view.samples));
  r.uploader->Upload(r.materials, 0, materials);
  r.uploader->Upload(r.pixel_offsets, 0, std::span<const std::uint32_t>(pixel_offsets));
  r.uploader->Upload(r.pixel_samples, 0, std::span<const std::uint32_t>(pixel_samples));
  if (textures) {
    OOC_CHECK(view.texture_color.size() == view.samples.size());
    r.texture_color = Buffer(context, budget, std::max<std::uint64_t>(4 * view.texture_color.size(), 4),
                             BufferKind::kStorage, "sample texture colours");
    r.uploader->Upload(r.texture_color, 0, std::span<const std::uint32_t>(view.texture_color));
  }
  r.uploader->WaitIdle();
  ComputeBatch clear(context);
  clear.Fill(r.accum, 0);
  clear.SubmitAndWait();
  return r;
}

}  // namespace ooc::shade::detail
