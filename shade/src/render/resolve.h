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
  // What the clamp compensation added to rgb (clamp_compensation.h), per pixel RGB; empty when
  // it did not run. The --aovs indirect layer adds it too.
  std::vector<float> compensation;
};

// Runs the resolve kernel over the window's pixels (each pixel's samples weighted, plus the
// emitters the camera sees where that effect is on) and reads its framebuffer part and its
// accumulators back: rgb per pixel of window.pixels (every pixel of the view for a single
// window), accum per sample of the window. Call after the scheduler has shaded the window.
ResolvedView Resolve(PreparedView& p, const SampleWindow& window);

// Adds a window's ResolvedView into the frame's `into` (sized for the whole view): its pixels'
// colours to theirs, its accumulators in place, its kernel time to the total.
void AddWindow(ResolvedView& into, const ResolvedView& part, const SampleWindow& window);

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
