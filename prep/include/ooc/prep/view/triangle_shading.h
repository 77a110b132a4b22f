// The shading attributes of a scene triangle that its geometry chunk does not carry (the
// chunk's layout::Triangle has positions, material and flags): the one place that maps
// SceneTriangle's shading fields to the records of the archive's shading chunks and back
// (format/shading_chunk.h). prep writes one record per chunk triangle while it streams the
// geometry chunks; the view stage, in `ooc-prep build` and in `ooc-prep view` alike, rebuilds
// each hit triangle from its chunk triangle and record, so the imported scene is not needed.
#pragma once

#include <cstddef>
#include <cstdint>

#include "ooc/format/layout.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {

// The fields this build writes for every triangle: SceneTriangle::n (corner normals) and
// SceneTriangle::uv (texture coordinates).
inline constexpr std::uint32_t kTriangleShadingFields = kShadingCornerNormals | kShadingUv;

// An empty record list for `triangle_count` triangles with kTriangleShadingFields.
ShadingChunk MakeShadingChunk(std::size_t triangle_count);
// Appends the record of `t` to `out` (fields kTriangleShadingFields).
void AppendTriangleShading(const SceneTriangle& t, ShadingChunk& out);

// The scene triangle of chunk triangle `tri` whose record is `record` of `shading`: positions
// and material from the chunk, the shading fields from the record (a field the record lacks
// stays as SceneTriangle's default: zero normals, so the geometric normal shades; zero uv).
// Precondition: record < shading.triangle_count, or shading.fields == 0 (no record at all).
SceneTriangle ChunkSceneTriangle(const layout::Triangle& tri, const ShadingChunk& shading,
                                 std::size_t record);

}  // namespace ooc::prep
