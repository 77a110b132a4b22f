// The submatrix device-memory model (see footprint.h).
#include "ooc/format/footprint.h"

#include <algorithm>
#include <limits>

#include "ooc/format/layout.h"

namespace ooc {
namespace {

static_assert(kFootprintSampleBytes == sizeof(layout::SurfaceSample));
static_assert(kFootprintMaterialBytes == sizeof(layout::Material));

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

std::uint64_t LightBlockBytesOnDevice(std::uint64_t payload_bytes, std::uint64_t slack) {
  return SatAdd(payload_bytes, slack);
}

std::uint64_t MeshBlockBytesOnDevice(std::uint64_t chunk_payload_bytes, std::uint64_t chunk_count,
                                     std::uint64_t slack) {
  // Nodes, refs, triangles and chunk records: four buffers. The arrays together are smaller
  // than the chunks' payloads (which hold them plus a header and padding).
  return SatAdd(SatAdd(SatMul(4, slack), chunk_payload_bytes),
                SatMul(chunk_count, kFootprintMeshChunkRecordBytes));
}

std::uint64_t CutStateBytesOnDevice(std::uint64_t sample_count, std::uint64_t cut_capacity,
                                    std::uint64_t entry_bytes, std::uint64_t slack) {
  return SatAdd(SatMul(SatMul(sample_count, cut_capacity), entry_bytes), slack);
}

std::uint64_t WindowReserveBytes(const WindowShape& w, std::uint64_t slack) {
  // samples, materials, accumulators, pixel offsets, pixel samples, framebuffer
  std::uint64_t buffers = 6, bytes = 0;
  bytes = SatAdd(bytes, SatMul(w.samples, kWindowSampleBytes));
  bytes = SatAdd(bytes, SatAdd(SatMul(w.pixels, kWindowPixelBytes), 4));
  bytes = SatAdd(bytes, SatMul(w.materials, kFootprintMaterialBytes));
  if (w.textures) {
    bytes = SatAdd(bytes, SatMul(std::max<std::uint64_t>(w.samples, 1), kWindowTextureColorBytes));
    ++buffers;
  }
  if (w.cut_scratch_bytes) {
    bytes = SatAdd(bytes, w.cut_scratch_bytes);
    ++buffers;
  }
  return SatAdd(SatAdd(bytes, SatMul(buffers, slack)), kShadeFixedDeviceBytes);
}

std::uint64_t WindowBytesPerSample(bool textures, std::uint64_t scratch_per_sample) {
  return kWindowSampleBytes + kWindowPixelBytes + (textures ? kWindowTextureColorBytes : 0) +
         scratch_per_sample;
}

std::uint64_t PromisedBudgetBytes(std::uint64_t vertex_bytes, std::uint64_t view_samples,
                                  std::uint64_t materials, bool textures) {
  const std::uint64_t samples = std::min(view_samples, kMinWindowSamples);
  return SatAdd(vertex_bytes,
                WindowReserveBytes({samples, samples, materials, textures, 0}, kPromisedBufferSlack));
}

}  // namespace ooc
