// libFuzzer target: ImportScene on arbitrary bytes as a .glb file (import_fuzz_common.h).
// Seed it with the scenes under examples/ and ../shared/scenes (docs/format.md, "Fuzzing").
#include "import_fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return ooc::prep::fuzz::ImportOne(data, size, ".glb");
}
