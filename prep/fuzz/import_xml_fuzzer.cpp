// libFuzzer target: ImportScene on arbitrary bytes as a Mitsuba 3 .xml scene (import_fuzz_common.h).
// Seed it with tests/data/cornell-box/scene.xml and use import_xml.dict (CONTRIBUTING.md).
#include "import_fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return ooc::prep::fuzz::ImportOne(data, size, ".xml");
}
