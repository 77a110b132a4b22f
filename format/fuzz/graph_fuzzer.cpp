// libFuzzer target: the graph file reader on arbitrary bytes. Seed it with
// tests/data/golden.oocg. An accepted graph must re-encode and read back to itself.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "ooc/format/error.h"
#include "ooc/format/graph.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const ooc::Graph g =
        ooc::GraphFromMemory(std::as_bytes(std::span<const std::uint8_t>(data, size)), "fuzz");
    std::uint64_t seen = 0;
    for (std::uint32_t i = 0; i < g.submatrix_count; ++i) seen += g.SubmatrixVertices(i).size();
    for (std::uint32_t j = 0; j < g.mesh_block_count; ++j) seen -= g.MeshBlockVertices(j).size();
    if (seen != 0) std::abort();
    if (!(ooc::GraphFromMemory(ooc::EncodeGraphFile(g)) == g)) std::abort();
  } catch (const ooc::Error&) {
  }
  return 0;
}
