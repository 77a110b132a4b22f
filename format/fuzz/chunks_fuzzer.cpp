// libFuzzer target: the typed payload decoders directly, without the archive around them (the
// first byte picks the decoder), so the fuzzer spends its time inside the hierarchy checks.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/format/shading_chunk.h"
#include "ooc/format/texture_chunk.h"
#include "ooc/format/view_chunk.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const auto payload = std::as_bytes(std::span<const std::uint8_t>(data + 1, size - 1));
  try {
    switch (data[0] % 9) {
      case 0: {
        const ooc::GeometryChunk g = ooc::DecodeGeometryChunk(payload, "fuzz");
        if (ooc::DecodeGeometryChunk(ooc::EncodeGeometryChunk(g), "again").refs != g.refs) std::abort();
        break;
      }
      case 1: {
        const ooc::LightTree t = ooc::DecodeLightTree(payload, "fuzz");
        if (ooc::DecodeLightTree(ooc::EncodeLightTree(t), "again").node_index != t.node_index) std::abort();
        break;
      }
      case 2:
        ooc::DecodeMaterials(payload, "fuzz");
        break;
      case 3:
        ooc::ManifestViews(ooc::ParseManifest(payload, "fuzz"));
        break;
      case 4:
        ooc::DecodeViewChunk(payload, "fuzz");
        break;
      case 5:
        ooc::DecodeMeshBlock(payload, 64, "fuzz");
        break;
      case 6: {
        const ooc::TextureImage t = ooc::DecodeTextureImage(payload, "fuzz");
        if (ooc::DecodeTextureImage(ooc::EncodeTextureImage(t), "again").texels != t.texels) std::abort();
        break;
      }
      case 7:
        ooc::DecodeMaterialTextures(payload, 64, 8, "fuzz");
        break;
      case 8: {
        const ooc::ShadingChunk s = ooc::DecodeShadingChunk(payload, "fuzz");
        if (ooc::DecodeShadingChunk(ooc::EncodeShadingChunk(s), "again").values != s.values) std::abort();
        break;
      }
    }
  } catch (const ooc::Error&) {
  }
  return 0;
}
