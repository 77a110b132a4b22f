// The importers' libFuzzer targets share this: the importers read files by path (an OBJ names
// its MTL, a glTF its buffers), so each input is written to a file with the format's extension
// in a private temporary directory, imported with ImportScene, and every triangle is checked
// finite with a material index in range. ooc::Error is the refusal the importers promise for
// bad input; anything else (another exception, a crash, a sanitizer report) is a finding.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep::fuzz {

inline int ImportOne(const std::uint8_t* data, std::size_t size, const char* extension) {
  static const std::filesystem::path dir = [] {
    ooc::SetLogLevel(ooc::LogLevel::kQuiet);  // a warning per input would bound the rate
    std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("ooc_import_fuzz_" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::filesystem::path file = dir / (std::string("input") + extension);
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  }
  try {
    const Scene scene = ImportScene(file);
    for (std::size_t i = 0; i < scene.triangles.size(); ++i) {
      const SceneTriangle& t = scene.triangles[i];
      for (const auto& p : t.p)
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) std::abort();
      if (t.material >= scene.materials.size()) std::abort();
    }
  } catch (const ooc::Error&) {
  }
  return 0;
}

}  // namespace ooc::prep::fuzz
