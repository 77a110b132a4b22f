// The shading chunk payload (ChunkKind::kShading, format 1.4): the per-triangle shading
// attributes of one geometry chunk (same id), in that chunk's triangle order. The geometry
// chunk holds what the shading kernels read (positions, material, flags); a view's surface
// samples also read these attributes, and `ooc-prep view` makes samples from the archive alone,
// after the imported scene is gone. They sit in their own chunk so the geometry chunks, which
// shade uploads as they are, stay as small as before. Bytes in docs/format.md.
//
//   0 u32 magic "SHAD"   4 u32 triangle_count T   8 u32 fields   12 u32 record_floats R
//  16 f32 records[T][R]: per triangle, the fields present, in bit order, each a fixed number
//     of floats (kShadingFields); the payload ends there.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace ooc {

// Field bits of a shading record, and their sizes. A decoder refuses a bit it does not know
// (kUnsupported: a newer writer's field it cannot skip without knowing its size).
//   kShadingCornerNormals: f32[9], the shading normal at v0, v1, v2 (xyz each); all zero when the
//   input had none (the geometric normal shades).
//   kShadingUv: f32[6], the texture coordinates at v0, v1, v2 (uv each; SceneTriangle::uv), all
//   zero when the input had none: a view added to a textured archive gets its samples' texture
//   colours from them.
inline constexpr std::uint32_t kShadingCornerNormals = 1u << 0;
inline constexpr std::uint32_t kShadingUv = 1u << 1;

struct ShadingFieldInfo {
  std::uint32_t bit;
  std::uint32_t floats;
  const char* name;
};
inline constexpr ShadingFieldInfo kShadingFields[] = {
    {kShadingCornerNormals, 9, "corner_normals"},
    {kShadingUv, 6, "uv"},
};
inline constexpr std::uint32_t kKnownShadingFields = kShadingCornerNormals | kShadingUv;
inline constexpr std::size_t kShadingHeaderBytes = 16;

// Floats per record for `fields` (only known bits; OOC_CHECK).
std::uint32_t ShadingRecordFloats(std::uint32_t fields);
// Where field `bit` starts inside a record of `fields`, in floats. Precondition: bit is in fields.
std::uint32_t ShadingFieldOffset(std::uint32_t fields, std::uint32_t bit);

// The records of one geometry chunk's triangles.
struct ShadingChunk {
  std::uint32_t fields = 0;
  std::vector<float> values;  // triangle_count() * ShadingRecordFloats(fields)
  std::size_t triangle_count = 0;
  // Record i (i < triangle_count).
  std::span<const float> Record(std::size_t i) const;
};

// Precondition (OOC_CHECK): known fields, values sized for triangle_count, finite values.
std::vector<std::byte> EncodeShadingChunk(const ShadingChunk& chunk);
// Validates magic, fields (unknown bit: kUnsupported), record_floats against the fields, the
// exact payload size, and finite values; throws Error(kBadInput) naming `where` and the payload
// byte offset. Safe on untrusted input.
ShadingChunk DecodeShadingChunk(std::span<const std::byte> payload, const std::string& where);

}  // namespace ooc
