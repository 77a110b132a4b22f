// The clamped energy given back: see clamp_compensation.h.
#include "clamp_compensation.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/vulkan/kernel_timer.h"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> clamp_compensation_spirv;
extern const std::span<const std::uint32_t> clamp_compensation_f64_spirv;
}  // namespace ooc::shaders

namespace ooc::shade::detail {
namespace {

// samples, accumulators, pixel offsets, pixel samples (the window's, as texel buffers); positions, normals,
// removed (split, whole), received, flags (the frame's); positions, normals, removed (split) as
// uniform texel buffers
constexpr std::uint32_t kBindings = 13;
constexpr std::uint32_t kTexelBindings = 0xFu | (1u << 10) | (1u << 11) | (1u << 12);

double Luminance(double r, double g, double b) { return 0.2126 * r + 0.7152 * g + 0.0722 * b; }

std::string Percent(double f) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g %%", 100.0 * f);
  return text;
}

}  // namespace

std::uint32_t ArchiveBounceCount(const nlohmann::json& manifest) {
  const auto scene = manifest.find("scene");
  if (scene == manifest.end() || !scene->is_object()) return 0;
  const auto bounces = scene->find("bounces");
  return bounces != scene->end() && bounces->is_number_unsigned() ? bounces->get<std::uint32_t>() : 0;
}

bool ClampCompensationMayRun(ClampCompensation mode, std::uint32_t bounces, bool shard) {
  if (mode == ClampCompensation::kOn) return true;
  return mode == ClampCompensation::kAuto && !shard && bounces >= kClampCompensationMinBounces;
}

ClampCompensationResult DecideClampCompensation(ClampCompensation mode, std::uint32_t bounces,
                                                double removed_fraction, bool shard) {
  ClampCompensationResult out;
  if (mode == ClampCompensation::kOff) {
    out.why = "--clamp-compensation off";
    return out;
  }
  if (mode == ClampCompensation::kAuto) {
    if (shard) {
      out.why = "a shard does not see the view's removed fraction (--clamp-compensation on forces it)";
      return out;
    }
    if (bounces < kClampCompensationMinBounces) {
      out.why = "the archive's VPLs have " + std::to_string(bounces) + " bounce(s), fewer than " +
                std::to_string(kClampCompensationMinBounces);
      return out;
    }
    if (!(removed_fraction >= kClampCompensationAuto)) {
      out.why = "the bound removed " + Percent(removed_fraction) + " of the light, below " +
                Percent(kClampCompensationAuto);
      return out;
    }
  }
  out.applied = true;
  out.why = mode == ClampCompensation::kOn
                ? "--clamp-compensation on"
                : std::to_string(bounces) + " bounces, and the bound removed " + Percent(removed_fraction) +
                      " of the light, at least " + Percent(kClampCompensationAuto);
  return out;
}

namespace {

static_assert(kClampCompensationRadius <= int(layout::kCompensationTile),
              "the spread looks for removed light one tile around its own");
static_assert(layout::kCompensationTile * layout::kCompensationTile == layout::kShadingLocalSize);

std::uint64_t Tiles(std::uint64_t width, std::uint64_t height) {
  const std::uint64_t t = layout::kCompensationTile;
  return ((width + t - 1) / t) * ((height + t - 1) / t);
}

// The flag words: the view's, one per tile, then a bit per pixel (rows of whole words).
std::uint64_t FlagBytes(std::uint64_t width, std::uint64_t height) {
  return 4 * (1 + Tiles(width, height) + height * ((width + 31) / 32));
}

}  // namespace

std::uint64_t ClampCompensationDeviceBytes(std::uint32_t width, std::uint32_t height, std::uint64_t slack) {
  const std::uint64_t pixels = std::uint64_t(width) * height;
  const std::uint64_t array = std::max<std::uint64_t>(16, pixels * (layout::kCompensationPixelBytes / 5));
  return 5 * (array + slack) + std::max<std::uint64_t>(16, FlagBytes(width, height)) + slack;
}

namespace {

std::uint32_t Low(double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, 8);
  return std::uint32_t(bits);
}
std::uint32_t High(double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, 8);
  return std::uint32_t(bits >> 32);
}

}  // namespace

ClampCompensationKernel::ClampCompensationKernel(const VulkanContext& context, DeviceBudget& budget,
                                                 std::uint32_t width, std::uint32_t height)
    : context_(context), budget_(budget), width_(width), height_(height), float64_(context.shader_float64()) {
  const VkDeviceSize bytes = std::uint64_t(width) * height * (layout::kCompensationPixelBytes / 5);
  positions_ = Buffer(context, budget, bytes, BufferKind::kStorage, "clamp compensation positions");
  normals_ = Buffer(context, budget, bytes, BufferKind::kStorage, "clamp compensation normals");
  removed_split_ = Buffer(context, budget, bytes, BufferKind::kStorage, "clamp compensation removed");
  removed_whole_ = Buffer(context, budget, bytes, BufferKind::kStorage, "clamp compensation removed (whole)");
  received_ = Buffer(context, budget, bytes, BufferKind::kStorage, "clamp compensation received");
  flags_ =
      Buffer(context, budget, FlagBytes(width, height), BufferKind::kStorage, "clamp compensation flags");
  position_texels_ = BufferView(context, positions_, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
  normal_texels_ = BufferView(context, normals_, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
  removed_texels_ = BufferView(context, removed_split_, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
  flag_texels_ = BufferView(context, flags_, VK_FORMAT_R32_UINT, 4);  // the spread's stand-ins at 2, 3
  ComputeBatch clear(context);
  for (const Buffer* b : {&positions_, &normals_, &removed_split_, &removed_whole_, &received_, &flags_})
    clear.Fill(*b, 0);
  clear.SubmitAndWait();
}

void ClampCompensationKernel::Run(ComputeBatch& batch, std::span<const BufferBinding> bindings,
                                  layout::CompensationParams params, std::uint64_t threads) {
  // Compiled at the first pass, not with the arrays: `plan` allocates the arrays (they are in
  // the reserve its windows are planned with) but never runs a pass.
  if (!pipeline_) {
    ComputePipelineDesc d;
    d.name = "clamp_compensation";
    d.spirv = float64_ ? shaders::clamp_compensation_f64_spirv : shaders::clamp_compensation_spirv;
    d.storage_buffer_count = kBindings;
    d.texel_buffer_mask = kTexelBindings;
    d.push_constant_bytes = sizeof(layout::CompensationParams);
    pipeline_ = std::make_unique<ComputePipeline>(context_, d);
  }
  const WorkgroupGrid g = MakeWorkgroupGrid(context_, threads, layout::kShadingLocalSize);
  params.group_count = g.group_count;
  params.group_multiplier = g.multiplier;
  params.radius = std::uint32_t(kClampCompensationRadius);
  params.cap = float(kClampCompensationCap);
  params.cos_f32 = float(kClampCompensationCos);
  params.cos_bits[0] = Low(kClampCompensationCos);
  params.cos_bits[1] = High(kClampCompensationCos);
  params.frame_width = width_;
  batch.Dispatch(*pipeline_, bindings, params, g);
  batch.ComputeBarrier();
}

std::vector<BufferBinding> ClampCompensationKernel::Bindings(
    std::initializer_list<BufferBinding> window) const {
  OOC_CHECK(window.size() == 4);
  std::vector<BufferBinding> b(window);
  b.insert(b.end(), {BufferBinding(positions_), BufferBinding(normals_), BufferBinding(removed_split_),
                     BufferBinding(removed_whole_), BufferBinding(received_), BufferBinding(flags_),
                     BufferBinding(positions_, position_texels_), BufferBinding(normals_, normal_texels_),
                     BufferBinding(removed_split_, removed_texels_)});
  OOC_CHECK(b.size() == kBindings);
  return b;
}

void ClampCompensationKernel::GatherWindow(const ResidentBuffers& r, std::uint64_t window_pixels) {
  if (window_pixels == 0) return;
  ComputeBatch batch(context_);
  KernelTimer timer(context_, 1);
  batch.SetTimer(&timer);
  // The window's buffers as texel buffers (the backend keeps views of its own).
  const BufferView samples(context_, r.samples, VK_FORMAT_R32G32B32A32_SFLOAT, 16),
      accum(context_, r.accum, VK_FORMAT_R32G32B32A32_SFLOAT, 16),
      offsets(context_, r.pixel_offsets, VK_FORMAT_R32_UINT, 4),
      pixel_samples(context_, r.pixel_samples, VK_FORMAT_R32_UINT, 4);
  const std::vector<BufferBinding> b =
      Bindings({BufferBinding(r.samples, samples), BufferBinding(r.accum, accum),
                BufferBinding(r.pixel_offsets, offsets), BufferBinding(r.pixel_samples, pixel_samples)});
  layout::CompensationParams p{};
  p.width = std::uint32_t(window_pixels);
  p.height = 1;
  p.pass = layout::kCompensationGather;
  Run(batch, b, p, window_pixels);
  batch.SubmitAndWait();
  for (const auto& [name, t] : timer.totals()) kernel_seconds_ += t.seconds;
}

ClampCompensationResult ClampCompensationKernel::Spread(float min_distance) {
  const std::uint64_t pixels = std::uint64_t(width_) * height_;
  ClampCompensationResult out;
  out.applied = true;
  if (pixels == 0) return out;
  {
    ComputeBatch batch(context_);
    KernelTimer timer(context_, 2);
    batch.SetTimer(&timer);
    // The count and the spread read the window's buffers nowhere: the frame's stand in for them.
    const std::vector<BufferBinding> b =
        Bindings({BufferBinding(positions_, position_texels_), BufferBinding(positions_, position_texels_),
                  BufferBinding(flags_, flag_texels_), BufferBinding(flags_, flag_texels_)});
    const double d2 = std::pow(kClampCompensationDistance * double(min_distance), 2.0);
    layout::CompensationParams p{};
    p.width = width_;
    p.height = height_;
    p.distance2_f32 = float(d2);
    p.distance2_bits[0] = Low(d2);
    p.distance2_bits[1] = High(d2);
    // A workgroup per tile (clamp_compensation_kernel.glsl).
    const std::uint64_t tiles = Tiles(width_, height_);
    p.pass = layout::kCompensationCount;
    Run(batch, b, p, tiles * layout::kShadingLocalSize);
    p.pass = layout::kCompensationSpread;
    Run(batch, b, p, tiles * layout::kShadingLocalSize);
    batch.SubmitAndWait();
    for (const auto& [name, t] : timer.totals()) kernel_seconds_ += t.seconds;
  }
  std::vector<float> received(4 * pixels);
  ReadBuffer(context_, budget_, received_, 0, std::span<float>(received));
  out.rgb.resize(3 * pixels);
  for (std::uint64_t q = 0; q < pixels; ++q) {
    for (int k = 0; k < 3; ++k) out.rgb[3 * q + k] = received[4 * q + k];
    out.luminance += received[4 * q + 3];
  }
  return out;
}

ClampCompensationResult CompensateClampingOnHost(const ViewChunk& view,
                                                 std::span<const layout::SampleAccum> accum,
                                                 float min_distance) {
  ClampCompensationResult out;
  const std::uint32_t width = view.width, height = view.height;
  const std::uint64_t pixels = std::uint64_t(width) * height;
  // Per pixel: its removed RGB and its first sample (position and normal of the spread).
  std::vector<float> removed(3 * pixels, 0.0f);
  std::vector<std::uint32_t> first(pixels, std::numeric_limits<std::uint32_t>::max());
  const bool split = std::all_of(accum.begin(), accum.end(),
                                 [](const layout::SampleAccum& a) { return a.split_cuts == a.cuts; });
  for (std::size_t s = 0; s < accum.size(); ++s) {
    const layout::SurfaceSample& smp = view.samples[s];
    if (first[smp.pixel] == std::numeric_limits<std::uint32_t>::max()) first[smp.pixel] = std::uint32_t(s);
    const layout::SampleAccum& a = accum[s];
    if (!(a.clamped_luminance > 0)) continue;
    const double kept = Luminance(a.radiance[0], a.radiance[1], a.radiance[2]);
    const double lum = std::min(double(a.clamped_luminance), kClampCompensationCap * std::max(kept, 0.0));
    if (!(lum > 0)) continue;
    double c[3];
    for (int k = 0; k < 3; ++k) c[k] = a.radiance[k] - (split ? a.direct[k] : 0.0f);
    double cl = Luminance(c[0], c[1], c[2]);
    if (!(cl > 0) || c[0] < 0 || c[1] < 0 || c[2] < 0) {
      for (int k = 0; k < 3; ++k) c[k] = std::max(0.0f, a.radiance[k]);
      cl = Luminance(c[0], c[1], c[2]);
    }
    if (!(cl > 0)) continue;
    for (int k = 0; k < 3; ++k)
      removed[3 * std::size_t(smp.pixel) + k] += float(smp.weight * lum * c[k] / cl);
  }
  // The spread: each pixel's removed light in equal shares over its neighbours on the same surface.
  out.rgb.assign(3 * pixels, 0.0f);
  const double d2 = std::pow(kClampCompensationDistance * double(min_distance), 2.0);
  const int radius = kClampCompensationRadius;
  std::vector<std::uint32_t> share;
  share.reserve(std::size_t(2 * radius + 1) * (2 * radius + 1));
  for (std::uint32_t y = 0; y < height; ++y) {
    for (std::uint32_t x = 0; x < width; ++x) {
      const std::uint64_t p = std::uint64_t(y) * width + x;
      const float* r = &removed[3 * p];
      if (!(r[0] > 0 || r[1] > 0 || r[2] > 0)) continue;
      const layout::SurfaceSample& sp = view.samples[first[p]];
      share.clear();
      const std::uint32_t y0 = y >= std::uint32_t(radius) ? y - radius : 0,
                          y1 = std::min(height - 1, y + radius);
      const std::uint32_t x0 = x >= std::uint32_t(radius) ? x - radius : 0,
                          x1 = std::min(width - 1, x + radius);
      for (std::uint32_t qy = y0; qy <= y1; ++qy) {
        for (std::uint32_t qx = x0; qx <= x1; ++qx) {
          const std::uint64_t q = std::uint64_t(qy) * width + qx;
          if (first[q] == std::numeric_limits<std::uint32_t>::max()) continue;
          const layout::SurfaceSample& sq = view.samples[first[q]];
          double dist2 = 0, cosine = 0;
          for (int k = 0; k < 3; ++k) {
            const double d = double(sq.position[k]) - sp.position[k];
            dist2 += d * d;
            cosine += double(sq.normal[k]) * sp.normal[k];
          }
          if (q == p || (dist2 <= d2 && cosine >= kClampCompensationCos)) share.push_back(std::uint32_t(q));
        }
      }
      const double w = 1.0 / double(share.size());
      for (std::uint32_t q : share)
        for (int k = 0; k < 3; ++k) out.rgb[3 * std::size_t(q) + k] += float(w * r[k]);
      out.luminance += Luminance(r[0], r[1], r[2]);
    }
  }
  out.applied = true;
  return out;
}

}  // namespace ooc::shade::detail
