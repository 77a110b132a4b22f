// RESOLVE: the resolve kernel over the framebuffer, the readbacks and the per-sample sums.
#include "resolve.h"

#include <algorithm>

#include "ooc/shade/vulkan/compute_pipeline.h"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> resolve_spirv;
}

namespace ooc::shade::detail {

ResolvedView Resolve(PreparedView& p, const SampleWindow& window) {
  const ViewChunk& view = p.opened.view;
  const ResidentBuffers& r = p.resident;
  const bool whole = window.pixels.empty();
  const std::uint64_t pixels = whole ? std::uint64_t(view.width) * view.height : window.pixels.size();
  // Several windows: the window's pixels as one row (the kernel only counts them).
  const std::uint32_t width = whole ? view.width : std::uint32_t(pixels), height = whole ? view.height : 1;
  KernelTime kernel;
  {
    ComputePipelineDesc d;
    d.name = "resolve";
    d.spirv = shaders::resolve_spirv;
    d.storage_buffer_count = 6;
    d.push_constant_bytes = sizeof(layout::ResolveParams);
    ComputePipeline resolve(p.context, d);
    ComputeBatch batch(p.context);
    KernelTimer timer(p.context, 1);
    batch.SetTimer(&timer);
    const WorkgroupGrid g = MakeWorkgroupGrid(p.context, pixels, layout::kShadingLocalSize);
    layout::ResolveParams rp{width, height, g.group_count, g.multiplier,
                             p.adds_visible_emitters ? layout::kResolveVisibleEmitters : 0u};
    const BufferBinding b[6] = {BufferBinding(r.samples),       BufferBinding(r.materials),
                                BufferBinding(r.accum),         BufferBinding(r.pixel_offsets),
                                BufferBinding(r.pixel_samples), BufferBinding(r.framebuffer)};
    batch.Dispatch(resolve, b, rp, g);
    batch.SubmitAndWait();
    if (!timer.totals().empty()) kernel = timer.totals().begin()->second;
  }
  ResolvedView out;
  out.kernel = kernel;
  out.rgb.resize(pixels * 3);
  ReadBuffer(p.context, p.budget, r.framebuffer, 0, std::span<float>(out.rgb));
  out.accum.resize(window.sample_count);
  if (!out.accum.empty())
    ReadBuffer(p.context, p.budget, r.accum, 0, std::span<layout::SampleAccum>(out.accum));
  return out;
}

void AddWindow(ResolvedView& into, const ResolvedView& part, const SampleWindow& window) {
  if (window.pixels.empty()) {
    into.rgb = part.rgb;
  } else {
    for (std::size_t k = 0; k < window.pixels.size(); ++k)
      for (int c = 0; c < 3; ++c) into.rgb[3 * std::size_t(window.pixels[k]) + c] += part.rgb[3 * k + c];
  }
  std::copy(part.accum.begin(), part.accum.end(), into.accum.begin() + window.sample_first);
  into.kernel.seconds += part.kernel.seconds;
  into.kernel.dispatches += part.kernel.dispatches;
}

SampleTotals SumSamples(const ViewChunk& view, std::span<const layout::SampleAccum> accum) {
  SampleTotals t;
  for (std::size_t s = 0; s < accum.size(); ++s) {
    const layout::SampleAccum& a = accum[s];
    const float weight = view.samples[s].weight;
    t.clamped_luminance += a.clamped_luminance * weight;
    t.error_bound += a.error_bound * weight;
    t.luminance += (0.2126 * a.radiance[0] + 0.7152 * a.radiance[1] + 0.0722 * a.radiance[2]) * weight;
    t.cut_size_sum += a.cut_size_sum;
    t.cuts += a.cuts;
    t.shadow_rays += a.shadow_rays;
  }
  return t;
}

}  // namespace ooc::shade::detail
