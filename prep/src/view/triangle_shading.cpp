// SceneTriangle's shading fields to and from the shading chunk records (triangle_shading.h).
#include "ooc/prep/view/triangle_shading.h"

#include "ooc/format/error.h"

namespace ooc::prep {

ShadingChunk MakeShadingChunk(std::size_t triangle_count) {
  ShadingChunk c;
  c.fields = kTriangleShadingFields;
  c.values.reserve(triangle_count * ShadingRecordFloats(c.fields));
  return c;
}

void AppendTriangleShading(const SceneTriangle& t, ShadingChunk& out) {
  OOC_CHECK(out.fields == kTriangleShadingFields);
  // In bit order: corner normals, then texture coordinates.
  for (const glm::vec3& n : t.n)
    for (int k = 0; k < 3; ++k) out.values.push_back(n[k]);
  for (const glm::vec2& uv : t.uv)
    for (int k = 0; k < 2; ++k) out.values.push_back(uv[k]);
  ++out.triangle_count;
}

SceneTriangle ChunkSceneTriangle(const layout::Triangle& tri, const ShadingChunk& shading,
                                 std::size_t record) {
  SceneTriangle t;
  for (int k = 0; k < 3; ++k) {
    t.p[0][k] = tri.v0[k];
    t.p[1][k] = tri.v1[k];
    t.p[2][k] = tri.v2[k];
  }
  t.material = tri.material;
  if (shading.fields == 0) return t;
  const std::span<const float> r = shading.Record(record);
  if (shading.fields & kShadingCornerNormals) {
    const std::uint32_t at = ShadingFieldOffset(shading.fields, kShadingCornerNormals);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) t.n[c][k] = r[at + 3 * c + k];
  }
  if (shading.fields & kShadingUv) {
    const std::uint32_t at = ShadingFieldOffset(shading.fields, kShadingUv);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 2; ++k) t.uv[c][k] = r[at + 2 * c + k];
  }
  return t;
}

}  // namespace ooc::prep
