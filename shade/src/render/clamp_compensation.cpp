// The clamped energy given back: see clamp_compensation.h.
#include "clamp_compensation.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

namespace ooc::shade::detail {
namespace {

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

ClampCompensationResult CompensateClamping(const ViewChunk& view, std::span<const layout::SampleAccum> accum,
                                           ClampCompensation mode, std::uint32_t bounces,
                                           double removed_fraction, float min_distance, bool shard) {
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
  out.why = mode == ClampCompensation::kOn
                ? "--clamp-compensation on"
                : std::to_string(bounces) + " bounces, and the bound removed " + Percent(removed_fraction) +
                      " of the light, at least " + Percent(kClampCompensationAuto);
  return out;
}

}  // namespace ooc::shade::detail
