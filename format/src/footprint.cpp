// The submatrix device-memory model (see footprint.h).
#include "ooc/format/footprint.h"

#include <limits>

#include "ooc/format/layout.h"

namespace ooc {
namespace {

static_assert(kFootprintSampleBytes == sizeof(layout::SurfaceSample));

constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();

std::uint64_t SatMul(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > kMax / a) return kMax;
  return a * b;
}

std::uint64_t SatAdd(std::uint64_t a, std::uint64_t b) { return a > kMax - b ? kMax : a + b; }

}  // namespace

std::uint64_t LightSubtreeBytes(std::uint64_t light_leaf_count, std::uint64_t light_internal_count) {
  const std::uint64_t nodes = SatAdd(light_leaf_count, light_internal_count);
  std::uint64_t bytes = SatMul(light_leaf_count, layout::kLightTreeLeafBytes);
  bytes = SatAdd(bytes, SatMul(light_internal_count, layout::kLightTreeInternalBytes));
  return SatAdd(bytes, SatMul(nodes, layout::kLightTreeIndexBytes));
}

std::uint64_t SampleStateBytes(std::uint64_t sample_count, std::uint32_t max_cut_size) {
  const std::uint64_t per_sample =
      kFootprintSampleBytes + std::uint64_t(max_cut_size) * kFootprintCutEntryBytes + kFootprintRadianceBytes;
  return SatMul(sample_count, per_sample);
}

std::uint64_t SubmatrixFootprintBytes(std::uint64_t sample_count, std::uint64_t light_leaf_count,
                                      std::uint64_t light_internal_count, std::uint32_t max_cut_size) {
  return SatAdd(LightSubtreeBytes(light_leaf_count, light_internal_count),
                SampleStateBytes(sample_count, max_cut_size));
}

}  // namespace ooc
