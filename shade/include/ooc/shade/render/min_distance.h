// The geometry-term bound: the 1/d² of a VPL's contribution is evaluated with d clamped from
// below to (fraction × the scene's size), which removes the spikes of VPLs next to a receiver
// at the cost of the energy it clamps away (a bias, reported in the stats' "clamping").
//
// By default the fraction shrinks with the VPL count N as N^(-1/4): 0.01 at 30,000 VPLs (the
// fixed fraction of the renders before 2026-12-25, which kept |bias| within 0.5 % on every shared
// scene there), 2.3 % at 1,000, 0.74 % at 100,000, never above 4 %. Why that power: a spike's
// variance falls as 1/(N d²) while the clamp's bias grows about as d, so the squared error
// a d² + b / (N d²) is least at d ∝ N^(-1/4); and the bound still vanishes as N grows, so the
// renders converge (docs/accuracy.md, "The geometry-term bound by the VPL count").
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace ooc::shade {

inline constexpr double kMinDistanceAt30kVpls = 0.01;
inline constexpr double kMaxMinDistanceFraction = 0.04;

// The default fraction for an archive of `vpls` VPLs (0: unknown, the 30,000-VPL fraction).
inline float MinDistanceFraction(std::uint64_t vpls) {
  if (vpls == 0) return float(kMinDistanceAt30kVpls);
  return float(
      std::min(kMaxMinDistanceFraction, kMinDistanceAt30kVpls * std::pow(30000.0 / double(vpls), 0.25)));
}

}  // namespace ooc::shade
