// RESOLVE: the shaded samples summed into the framebuffer, read back with their accumulators.
#pragma once

#include <span>
#include <vector>

#include "ooc/shade/vulkan/kernel_timer.h"
#include "prepared_view.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {

struct ResolvedView {
  std::vector<float> rgb;                  // width x height RGB, row-major, top row first
  std::vector<layout::SampleAccum> accum;  // per sample: what the shading kernels summed
  KernelTime kernel;                       // the resolve kernel's device time (timestamps)
};

// Runs the resolve kernel (each pixel's samples weighted, plus the emitters the camera sees
// where that effect is on) and reads the framebuffer and the accumulators back. Call after
// the scheduler has shaded every vertex.
ResolvedView Resolve(PreparedView& p);

// The view's samples' accumulators summed, for the stats; luminances weighted by the samples'
// pixel weights.
struct SampleTotals {
  double clamped_luminance = 0;  // what the geometry-term bound removed
  double luminance = 0;          // what was kept
  double cut_size_sum = 0, cuts = 0, shadow_rays = 0;
  double error_bound = 0;  // the samples' lightcut error bounds (with --aovs)
};
SampleTotals SumSamples(const ViewChunk& view, std::span<const layout::SampleAccum> accum);

}  // namespace ooc::shade::detail
