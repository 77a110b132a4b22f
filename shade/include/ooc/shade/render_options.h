// Options of `ooc-shade render` (DESIGN §10), also the body of a serve job.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace ooc::shade {

struct RenderOptions {
  std::filesystem::path archive;
  std::filesystem::path output;          // -o OUT.exr
  std::string view = "main";             // --view
  std::uint64_t device_budget = 0;       // --device-budget; 0 = the device's own limit
  std::string strategy = "naive1";       // --strategy
  float error = 0.01f;                   // --error: lightcut relative error threshold
  bool exact = false;                    // --exact: every VPL at every sample
  std::filesystem::path stats;           // --stats STATS.json (empty: none)
  std::filesystem::path png;             // --png PREVIEW.png (empty: none)
  bool aovs = false;                     // --aovs: direct, indirect, cut_size layers in the EXR
  std::string device;                    // --device: index or name substring; empty = prefer discrete
  std::string effects;                   // --effects NAME=on|off[,...]: force an effect (issue 7)
};

}  // namespace ooc::shade
