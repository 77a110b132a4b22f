// Compensation of the energy the geometry-term bound removes (issue 17, docs/accuracy.md "The
// clamped energy given back").
//
// INTEGRATE clamps d² in 1/d² from below to d_min² and sums, per sample, the luminance that
// bound removed from its unoccluded cut entries (E · f · (G - G_clamped) at each entry's
// representative): an unbiased estimate of the light the bound takes from that sample, but a
// spiky one (it is the spike the bound exists to remove). The compensation gives it back after
// the render, on the device (CLAMPCOMPENSATION, shaders/kernels/clamp_compensation_kernel.glsl):
//   1. each sample's removed luminance, at most kClampCompensationCap times the luminance it
//      kept (the far tail of the spikes stays removed, and is reported), with the chromaticity of
//      the sample's indirect radiance (of its whole radiance where the archive has no bounce
//      numbers), is summed into its pixel, window by window while the samples' accumulators are
//      on the device;
//   2. each pixel's sum is spread over the pixels within kClampCompensationRadius pixels whose
//      first sample lies within kClampCompensationDistance × d_min of its own and faces within
//      ~25° of its normal, in equal shares that sum to one (so no energy is created or lost:
//      the image's total gains exactly the compensated luminance), and added to the image. The
//      device gathers what each pixel receives (the share test is symmetric) rather than
//      scattering it, so the sums are the same on every run.
// The removed light sits within d_min of a corner or contact, so the spread moves it a few
// pixels along the same surface: a local blur of an unbiased estimate, which keeps the image's
// mean while it takes the spikes down by the number of pixels that share them.
//
// By default (auto) it runs where the archive's VPLs have two bounces or more and the render
// removed at least kClampCompensationAuto of the image's light: with full global illumination
// light gathers in the corners, and the shared boxes lost 0.23-1.1 % there (docs/accuracy.md);
// at one bounce they lose up to 0.48 % (1k VPLs, one seed) and meet the bias goal without it, so
// those images do not change. on and off force it. A shard cannot see the whole view's fraction:
// auto is off there, on applies to each shard's part (the spread is linear, so the merged
// shards equal the whole render's).
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "ooc/format/view_chunk.h"
#include "ooc/shade/render/render_options.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "resident_buffers.h"
#include "shading_layout.glsl"

namespace ooc::shade::detail {

inline constexpr double kClampCompensationAuto = 0.001;  // removed fraction from which auto compensates
inline constexpr std::uint32_t kClampCompensationMinBounces = 2;  // ... in an archive of this many bounces
inline constexpr double kClampCompensationCap = 4.0;              // removed ≤ this × kept, per sample
inline constexpr int kClampCompensationRadius = 8;                // pixels
inline constexpr double kClampCompensationDistance = 4.0;         // × d_min, world distance of the spread
inline constexpr double kClampCompensationCos = 0.9;              // normals' cosine for the spread

struct ClampCompensationResult {
  bool applied = false;
  std::string why;         // the decision, for the stats
  double luminance = 0;    // luminance added to the image (sample weights included)
  std::vector<float> rgb;  // width × height RGB added to the image; empty when not applied
};

// Whether the compensation applies (mode, the archive's bounces, removed_fraction, shard), and
// why: the result without rgb.
ClampCompensationResult DecideClampCompensation(ClampCompensation mode, std::uint32_t bounces,
                                                double removed_fraction, bool shard);

// The archive's bounce count (the manifest's scene.bounces; 0 where it has none).
std::uint32_t ArchiveBounceCount(const nlohmann::json& manifest);

// Whether the compensation can run for this render (before the removed fraction is known): then
// the render allocates ClampCompensationKernel's arrays before the reserve is fixed (device:
// ClampCompensationDeviceBytes), and the host budget counts kClampCompensationBytesPerPixel (the
// received RGB and luminance read back, and the RGB added, floats).
bool ClampCompensationMayRun(ClampCompensation mode, std::uint32_t bounces, bool shard);
inline constexpr std::uint64_t kClampCompensationBytesPerPixel = 28;
// The device bytes of ClampCompensationKernel for a width × height frame: five arrays of
// layout::kCompensationPixelBytes / 5 per pixel and the flags (a word, one per 8 × 8 tile and a
// bit per pixel), `slack` each.
std::uint64_t ClampCompensationDeviceBytes(std::uint32_t width, std::uint32_t height, std::uint64_t slack);

// CLAMPCOMPENSATION over a frame of width × height pixels: its arrays (allocated against the
// budget, cleared) and its pipeline (the f64 share test where the device has shaderFloat64).
// Destroy before the context and the budget.
class ClampCompensationKernel {
 public:
  ClampCompensationKernel(const VulkanContext& context, DeviceBudget& budget, std::uint32_t width,
                          std::uint32_t height);
  // After a window's shading, before the next window is loaded: its samples' removed RGB into
  // their pixels, from the resident buffers (LoadWindow's pixel index over `window_pixels`).
  void GatherWindow(const ResidentBuffers& r, std::uint64_t window_pixels);
  // After the last window: the spread, read back (applied, luminance and rgb set; why empty).
  ClampCompensationResult Spread(float min_distance);
  // The device time of the dispatches so far (timestamps; zero where the device has none).
  double kernel_seconds() const { return kernel_seconds_; }
  bool float64() const { return float64_; }

 private:
  // A pass's bindings: the window's four (the sample window's buffers, or stand-ins for a pass
  // that reads none), then the frame's arrays.
  std::vector<BufferBinding> Bindings(std::initializer_list<BufferBinding> window) const;
  void Run(ComputeBatch& batch, std::span<const BufferBinding> bindings, layout::CompensationParams params,
           std::uint64_t threads);
  const VulkanContext& context_;
  DeviceBudget& budget_;
  std::uint32_t width_, height_;
  bool float64_;
  std::unique_ptr<ComputePipeline> pipeline_;
  Buffer positions_, normals_, removed_split_, removed_whole_, received_, flags_;
  BufferView position_texels_, normal_texels_, removed_texels_, flag_texels_;  // after the buffers
  double kernel_seconds_ = 0;
};

// The host's spread, as the render computed it before CLAMPCOMPENSATION (O(pixels × 289) on one
// core): the tests' and bench/clamp_compensation_bench's reference only, never the render's.
ClampCompensationResult CompensateClampingOnHost(const ViewChunk& view,
                                                 std::span<const layout::SampleAccum> accum,
                                                 float min_distance);

}  // namespace ooc::shade::detail
