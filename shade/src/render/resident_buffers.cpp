// The per-view device buffers that stay resident for a window of samples: allocation, upload, clear.
#include "resident_buffers.h"

#include <algorithm>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {

ResidentBuffers AllocateResidentBuffers(const VulkanContext& context, DeviceBudget& budget,
                                        std::uint64_t sample_capacity, std::uint64_t pixel_capacity,
                                        std::span<const layout::Material> materials, bool recompute,
                                        std::uint64_t cut_scratch_bytes, bool textures) {
  ResidentBuffers r;
  r.uploader = std::make_unique<Uploader>(context, budget);
  r.samples = Buffer(context, budget, sample_capacity * sizeof(layout::SurfaceSample), BufferKind::kStorage,
                     "samples");
  r.materials =
      Buffer(context, budget, materials.size() * sizeof(layout::Material), BufferKind::kStorage, "materials");
  r.accum = Buffer(context, budget, sample_capacity * sizeof(layout::SampleAccum), BufferKind::kStorage,
                   "sample accumulators");
  r.pixel_offsets = Buffer(context, budget, (pixel_capacity + 1) * 4, BufferKind::kStorage, "pixel offsets");
  r.pixel_samples = Buffer(context, budget, sample_capacity * 4, BufferKind::kStorage, "pixel samples");
  r.framebuffer =
      Buffer(context, budget, pixel_capacity * 3 * sizeof(float), BufferKind::kStorage, "framebuffer");
  if (recompute)
    r.cut_scratch = Buffer(context, budget, std::max<std::uint64_t>(cut_scratch_bytes, 4),
                           BufferKind::kStorage, "cut scratch");
  if (textures)
    r.texture_color = Buffer(context, budget, std::max<std::uint64_t>(4 * sample_capacity, 4),
                             BufferKind::kStorage, "sample texture colours");
  r.uploader->Upload(r.materials, 0, materials);
  r.uploader->WaitIdle();
  return r;
}

void LoadWindow(const VulkanContext& context, ResidentBuffers& r, const ViewChunk& view, std::uint32_t first,
                std::uint32_t count, std::span<const std::uint32_t> pixels) {
  OOC_CHECK(std::uint64_t(first) + count <= view.samples.size());
  OOC_CHECK(!pixels.empty() || (first == 0 && count == view.samples.size()));
  const std::span<const layout::SurfaceSample> samples(view.samples.data() + first, count);
  // The pixel of each sample: the view's, or its place among the window's pixels.
  auto pixel_of = [&](const layout::SurfaceSample& s) -> std::uint32_t {
    if (pixels.empty()) return s.pixel;
    return std::uint32_t(std::lower_bound(pixels.begin(), pixels.end(), s.pixel) - pixels.begin());
  };
  // The samples of each pixel, by a counting sort on the sample's pixel: RESOLVE sums them.
  const std::uint64_t pixel_count = pixels.empty() ? std::uint64_t(view.width) * view.height : pixels.size();
  std::vector<std::uint32_t> pixel_offsets(pixel_count + 1, 0), pixel_samples(count);
  for (const auto& s : samples) ++pixel_offsets[pixel_of(s) + 1];
  for (std::uint64_t p = 0; p < pixel_count; ++p) pixel_offsets[p + 1] += pixel_offsets[p];
  {
    std::vector<std::uint32_t> fill(pixel_offsets.begin(), pixel_offsets.end() - 1);
    for (std::uint32_t s = 0; s < count; ++s) pixel_samples[fill[pixel_of(samples[s])]++] = s;
  }
  r.uploader->Upload(r.samples, 0, samples);
  r.uploader->Upload(r.pixel_offsets, 0, std::span<const std::uint32_t>(pixel_offsets));
  r.uploader->Upload(r.pixel_samples, 0, std::span<const std::uint32_t>(pixel_samples));
  if (r.texture_color) {
    OOC_CHECK(view.texture_color.size() == view.samples.size());
    r.uploader->Upload(r.texture_color, 0,
                       std::span<const std::uint32_t>(view.texture_color.data() + first, count));
  }
  r.uploader->WaitIdle();
  ComputeBatch clear(context);
  clear.Fill(r.accum, 0);
  clear.SubmitAndWait();
}

}  // namespace ooc::shade::detail
