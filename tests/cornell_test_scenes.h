// The Cornell box scenes the end-to-end tests prep (examples/cornell-box), and its camera.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <string>

#include "ooc/prep/build/build_options.h"

namespace ooc::testing {

inline std::filesystem::path CornellBoxScene() {
  return std::filesystem::path(OOC_SOURCE_DIR) / "examples/cornell-box/scene.obj";
}

// Build options for `input` with the camera of examples/cornell-box/README.md and
// ../shared/scenes/cornell-box/case.json, a size x size view, `vpls` VPLs and `bounces` bounces.
inline prep::BuildOptions CornellOptions(const std::filesystem::path& input,
                                         const std::filesystem::path& output, std::uint32_t size,
                                         std::uint64_t vpls, std::uint32_t bounces) {
  prep::BuildOptions o;
  o.input = input;
  o.output = output;
  o.camera.eye = glm::vec3(0, 0, 3.9f);
  o.camera.target = glm::vec3(0, 0, 2.9f);
  o.camera.up = glm::vec3(0, 1, 0);
  o.camera.fov_deg = 39.3077f;
  o.camera.fov_axis = prep::FovAxis::kSmaller;
  o.width = o.height = size;
  o.vpls = vpls;
  o.bounces = bounces;
  return o;
}

// Writes the glossy variant of the Cornell box into `dir` (created if needed): examples/cornell-box
// with a specular lobe (Ks 0.5, Ns 60) on the white walls. Returns its scene.obj.
inline std::filesystem::path WriteGlossyCornellBox(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  const fs::path src = CornellBoxScene().parent_path();
  fs::create_directories(dir);
  fs::copy_file(src / "scene.obj", dir / "scene.obj", fs::copy_options::overwrite_existing);
  std::ifstream in(src / "scene.mtl");
  std::ofstream out(dir / "scene.mtl");
  std::string line;
  while (std::getline(in, line)) {
    out << line << "\n";
    if (line == "newmtl white") out << "Ks 0.5 0.5 0.5\nNs 60\n";
  }
  return dir / "scene.obj";
}

}  // namespace ooc::testing
