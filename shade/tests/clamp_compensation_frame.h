// A synthetic frame for CLAMPCOMPENSATION against its host reference (shade/tests and
// bench/clamp_compensation_bench.cpp): a camera looking into a corner, the floor (normal +y) in
// the image's lower part and the back wall (normal +z) above it, 1 to max_spp samples per pixel
// jittered within it (weights 1/spp), stored in a shuffled order as the sample tree orders
// them (a pixel's first sample is its lowest index), a few pixels without any. The samples
// within kNear of the corner line (a fraction `near` of the rows) have clamped light, capped
// for some by the 4x rule; radiance and its direct part vary so that both chromaticity rules
// and their fallbacks occur. d_min is a pixel's world size: the spread then reaches ~4 pixels.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "clamp_compensation.h"
#include "ooc/format/view_chunk.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/vulkan_context.h"
#include "resident_buffers.h"
#include "shading_layout.glsl"

namespace ooc::testing {

struct CompensationFrame {
  ViewChunk view;
  std::vector<layout::SampleAccum> accum;
  float min_distance = 0;
};

inline CompensationFrame MakeCompensationFrame(std::uint32_t width, std::uint32_t height, std::uint32_t seed,
                                               bool split, double near = 0.25, std::uint32_t max_spp = 3) {
  CompensationFrame f;
  f.view.width = width;
  f.view.height = height;
  f.view.spp = max_spp;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float pixel = 1.0f / float(width);  // world size of a pixel
  f.min_distance = pixel;
  const std::uint32_t corner = height / 2;  // the row where the wall meets the floor
  const float band = float(near) * 0.5f * float(height) * pixel;
  for (std::uint32_t y = 0; y < height; ++y)
    for (std::uint32_t x = 0; x < width; ++x) {
      if (u(rng) < 0.01f) continue;  // no sample (a miss)
      const std::uint32_t spp = 1 + std::uint32_t(u(rng) * float(max_spp)) % max_spp;
      for (std::uint32_t k = 0; k < spp; ++k) {
        layout::SurfaceSample s{};
        const float sx = (float(x) + u(rng)) * pixel, sy = (float(y) + u(rng)) * pixel;
        const float c = float(corner) * pixel;
        float distance;     // to the corner line
        if (y >= corner) {  // floor: rows below the corner come toward the camera
          s.position[0] = sx;
          s.position[1] = 0.0f;
          s.position[2] = sy - c;
          s.normal[1] = 1.0f;
          distance = sy - c;
        } else {  // wall
          s.position[0] = sx;
          s.position[1] = c - sy;
          s.position[2] = 0.0f;
          s.normal[2] = 1.0f;
          distance = c - sy;
        }
        s.pixel = y * width + x;
        s.weight = 1.0f / float(spp);
        s.wo[2] = 1.0f;
        f.view.samples.push_back(s);
        layout::SampleAccum a{};
        for (int i = 0; i < 3; ++i) a.radiance[i] = 0.05f + 0.5f * u(rng);
        const float d = u(rng);
        for (int i = 0; i < 3; ++i) a.direct[i] = d < 0.1f ? a.radiance[i] * 1.2f : a.radiance[i] * d;
        if (distance < band) a.clamped_luminance = (u(rng) < 0.1f ? 10.0f : 0.5f) * u(rng);
        a.cuts = 1.0f;
        a.split_cuts = split || u(rng) < 0.5f ? 1.0f : 0.0f;
        f.accum.push_back(a);
      }
    }
  // The sample tree's order: runs of neighbours, shuffled.
  std::vector<std::uint32_t> order(f.view.samples.size());
  std::iota(order.begin(), order.end(), 0u);
  for (std::size_t i = 0; i + 64 <= order.size(); i += 64)
    std::shuffle(order.begin() + i, order.begin() + i + 64, rng);
  std::vector<layout::SurfaceSample> samples(order.size());
  std::vector<layout::SampleAccum> accum(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    samples[i] = f.view.samples[order[i]];
    accum[i] = f.accum[order[i]];
  }
  f.view.samples = std::move(samples);
  f.accum = std::move(accum);
  return f;
}

// CLAMPCOMPENSATION over the frame as the render runs it: the samples in `windows` contiguous
// windows of about equal size (each its own pixel index, as MakeWindows cuts them; one window:
// the whole view), each window's accumulators uploaded where INTEGRATE would have left them,
// gathered, then the spread.
inline shade::detail::ClampCompensationResult RunCompensationKernel(const shade::VulkanContext& context,
                                                                    shade::DeviceBudget& budget,
                                                                    const CompensationFrame& f,
                                                                    std::uint32_t windows) {
  const ViewChunk& view = f.view;
  const std::uint64_t n = view.samples.size(), per = (n + windows - 1) / windows;
  const layout::Material material{};
  shade::detail::ResidentBuffers r = shade::detail::AllocateResidentBuffers(
      context, budget, std::max<std::uint64_t>(per, 1), std::uint64_t(view.width) * view.height,
      std::span<const layout::Material>(&material, 1), false, 0, false);
  shade::detail::ClampCompensationKernel kernel(context, budget, view.width, view.height);
  for (std::uint64_t first = 0; first < n; first += per) {
    const std::uint32_t count = std::uint32_t(std::min(per, n - first));
    std::vector<std::uint32_t> pixels;
    if (windows > 1) {
      for (std::uint64_t s = first; s < first + count; ++s) pixels.push_back(view.samples[s].pixel);
      std::sort(pixels.begin(), pixels.end());
      pixels.erase(std::unique(pixels.begin(), pixels.end()), pixels.end());
    }
    shade::detail::LoadWindow(context, r, view, std::uint32_t(first), count, pixels);
    r.uploader->Upload(r.accum, 0, std::span<const layout::SampleAccum>(f.accum.data() + first, count));
    r.uploader->WaitIdle();
    kernel.GatherWindow(r, windows > 1 ? pixels.size() : std::uint64_t(view.width) * view.height);
  }
  return kernel.Spread(f.min_distance);
}

// The largest absolute difference of two images' values, and their relMSE (mean over values
// of (a - b)^2 / (b^2 + 1e-4), b the reference; the accuracy docs' metric on whole images).
struct ImageDifference {
  double max_abs = 0, rel_mse = 0;
};
inline ImageDifference CompareImages(const std::vector<float>& a, const std::vector<float>& reference) {
  ImageDifference d;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double e = double(a[i]) - reference[i];
    d.max_abs = std::max(d.max_abs, std::abs(e));
    d.rel_mse += e * e / (double(reference[i]) * reference[i] + 1e-4);
  }
  if (!a.empty()) d.rel_mse /= double(a.size());
  return d;
}

}  // namespace ooc::testing
