// The shading chunk payload: per-triangle shading attributes of a geometry chunk (shading_chunk.h).
#include "ooc/format/shading_chunk.h"

#include <cmath>

#include "bytes.h"
#include "ooc/format/error.h"

namespace ooc {
namespace {

constexpr std::uint32_t kShadingMagic = 0x44414853u;  // "SHAD"

}  // namespace

std::uint32_t ShadingRecordFloats(std::uint32_t fields) {
  OOC_CHECK((fields & ~kKnownShadingFields) == 0);
  std::uint32_t n = 0;
  for (const ShadingFieldInfo& f : kShadingFields)
    if (fields & f.bit) n += f.floats;
  return n;
}

std::uint32_t ShadingFieldOffset(std::uint32_t fields, std::uint32_t bit) {
  OOC_CHECK((fields & bit) != 0 && (fields & ~kKnownShadingFields) == 0);
  std::uint32_t n = 0;
  for (const ShadingFieldInfo& f : kShadingFields) {
    if (f.bit == bit) return n;
    if (fields & f.bit) n += f.floats;
  }
  OOC_CHECK(false);
  return 0;
}

std::span<const float> ShadingChunk::Record(std::size_t i) const {
  const std::size_t r = ShadingRecordFloats(fields);
  OOC_CHECK(i < triangle_count);
  return std::span<const float>(values).subspan(i * r, r);
}

std::vector<std::byte> EncodeShadingChunk(const ShadingChunk& chunk) {
  const std::uint64_t r = ShadingRecordFloats(chunk.fields);
  OOC_CHECK(chunk.values.size() == chunk.triangle_count * r && chunk.triangle_count <= UINT32_MAX);
  for (float v : chunk.values) OOC_CHECK(std::isfinite(v));
  std::vector<std::byte> out(kShadingHeaderBytes + 4 * chunk.values.size());
  detail::Store<std::uint32_t>(out, 0, kShadingMagic);
  detail::Store<std::uint32_t>(out, 4, std::uint32_t(chunk.triangle_count));
  detail::Store<std::uint32_t>(out, 8, chunk.fields);
  detail::Store<std::uint32_t>(out, 12, std::uint32_t(r));
  detail::StoreArray(out, kShadingHeaderBytes, chunk.values);
  return out;
}

ShadingChunk DecodeShadingChunk(std::span<const std::byte> payload, const std::string& where) {
  auto fail = [&](std::uint64_t offset, const std::string& what) {
    ThrowBadInput(where + ": shading payload byte offset " + std::to_string(offset) + ": " + what);
  };
  if (payload.size() < kShadingHeaderBytes)
    fail(0, "payload of " + std::to_string(payload.size()) + " bytes is smaller than its 16-byte header");
  if (detail::Load<std::uint32_t>(payload, 0) != kShadingMagic) fail(0, "bad magic (expected \"SHAD\")");
  ShadingChunk c;
  c.triangle_count = detail::Load<std::uint32_t>(payload, 4);
  c.fields = detail::Load<std::uint32_t>(payload, 8);
  const std::uint32_t record_floats = detail::Load<std::uint32_t>(payload, 12);
  if (const std::uint32_t unknown = c.fields & ~kKnownShadingFields)
    ThrowUnsupported(where + ": shading payload byte offset 8: field bit " +
                     std::to_string(std::countr_zero(unknown)) +
                     " is unknown to this build (written by a newer ooc-prep)");
  if (record_floats != ShadingRecordFloats(c.fields))
    fail(12, "record_floats " + std::to_string(record_floats) + " does not match the fields (" +
                 std::to_string(ShadingRecordFloats(c.fields)) + ")");
  const std::uint64_t want = kShadingHeaderBytes + 4ull * record_floats * c.triangle_count;
  if (payload.size() != want)
    fail(payload.size() < want ? payload.size() : want,
         "payload is " + std::to_string(payload.size()) + " bytes, " + std::to_string(c.triangle_count) +
             " records of " + std::to_string(record_floats) + " floats need " + std::to_string(want));
  c.values = detail::LoadArray<float>(payload, kShadingHeaderBytes, c.triangle_count * record_floats);
  for (std::size_t i = 0; i < c.values.size(); ++i)
    if (!std::isfinite(c.values[i])) fail(kShadingHeaderBytes + 4 * i, "non-finite value");
  return c;
}

}  // namespace ooc
