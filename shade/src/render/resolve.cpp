// RESOLVE: the resolve kernel over the framebuffer, the readbacks and the per-sample sums.
#include "resolve.h"

#include "ooc/shade/vulkan/compute_pipeline.h"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> resolve_spirv;
}

namespace ooc::shade::detail {

ResolvedView Resolve(PreparedView& p) {
  const ViewChunk& view = p.opened.view;
  const ResidentBuffers& r = p.resident;
  const std::uint64_t pixels = std::uint64_t(view.width) * view.height;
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
    layout::ResolveParams rp{view.width, view.height, g.group_count, g.multiplier,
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
  out.accum.resize(view.samples.size());
  if (!out.accum.empty())
    ReadBuffer(p.context, p.budget, r.accum, 0, std::span<layout::SampleAccum>(out.accum));
  return out;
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
