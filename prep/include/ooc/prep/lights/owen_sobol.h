// Quasi-Monte Carlo points for the light paths: the first two dimensions of the Sobol sequence,
// Owen-scrambled by hashing and with a shuffled index (Burley 2020, "Practical Hash-based Owen
// Scrambling"), one independently scrambled pair per decision of a path ("padding").
//
// Why: Instant radiosity (Keller 1997) places its VPLs with low-discrepancy points; with
// independent random numbers a few thousand VPLs cluster and leave holes, and that structured
// noise is most of a lightcut render's error at the counts a user picks for speed. Scrambled
// Sobol points keep every VPL uniformly distributed (the estimator stays unbiased), while the
// first 2^m paths of a pair form a (0,m,2)-net: one point in every elementary interval of area
// 2^-m, so the emitter points and first bounce directions of N paths are stratified.
//
// Everything is a pure function of (seed, pair, path index), so a path's numbers never depend
// on which thread or wave traced it.
#pragma once

#include <cstdint>

namespace ooc::prep {

inline std::uint32_t ReverseBits32(std::uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  x = ((x >> 8) & 0x00FF00FFu) | ((x & 0x00FF00FFu) << 8);
  return (x >> 16) | (x << 16);
}

// A hash in which every output bit depends only on the input bits at or below it (additions,
// odd multiplications and x ^= x · even carry upward only). Applied to a bit-reversed value it
// flips each digit depending on the digits before it: an Owen scramble (Laine and Karras 2011,
// with Burley's constants).
inline std::uint32_t OwenHash(std::uint32_t x, std::uint32_t seed) {
  x ^= x * 0x3d20adeau;
  x += seed;
  x *= (seed >> 16) | 1u;
  x ^= x * 0x05526c56u;
  x ^= x * 0x53a22864u;
  return x;
}

// Owen scrambling of a 32-bit fixed-point value in [0, 1) (most significant bit first).
inline std::uint32_t NestedUniformScramble(std::uint32_t x, std::uint32_t seed) {
  return ReverseBits32(OwenHash(ReverseBits32(x), seed));
}

// Sobol dimension 1 (dimension 0 is the bit-reversed index): the Pascal matrix mod 2.
inline std::uint32_t SobolDimension1(std::uint32_t index) {
  std::uint32_t r = 0;
  for (std::uint32_t v = 1u << 31; index != 0; index >>= 1, v ^= v >> 1)
    if (index & 1u) r ^= v;
  return r;
}

inline std::uint32_t HashCombine(std::uint32_t seed, std::uint32_t v) {
  return seed ^ (v + 0x9e3779b9u + (seed << 6) + (seed >> 2));
}

struct OwenSobolPoint {
  double u, v;  // in [0, 1)
};

// Point `index` of pair `seed`: its index shuffled by an Owen scramble (which maps every aligned
// block of 2^m indices onto an aligned block, so prefixes stay nets), then both coordinates
// scrambled with their own seeds.
inline OwenSobolPoint OwenSobol2D(std::uint32_t index, std::uint32_t seed) {
  const std::uint32_t i = NestedUniformScramble(index, seed);
  const std::uint32_t x = NestedUniformScramble(ReverseBits32(i), HashCombine(seed, 1));
  const std::uint32_t y = NestedUniformScramble(SobolDimension1(i), HashCombine(seed, 2));
  return {double(x) * 0x1p-32, double(y) * 0x1p-32};
}

}  // namespace ooc::prep
