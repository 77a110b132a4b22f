// --cut-state names (cut_state.h).
#include "ooc/shade/core/cut_state.h"

#include <string>

#include "ooc/format/error.h"

namespace ooc::shade {

CutState ParseCutState(std::string_view name) {
  if (name == "stored") return CutState::kStored;
  if (name == "recomputed") return CutState::kRecomputed;
  ThrowBadArguments("--cut-state '" + std::string(name) + "': unknown; expected stored or recomputed");
}

const char* CutStateName(CutState state) { return state == CutState::kRecomputed ? "recomputed" : "stored"; }

}  // namespace ooc::shade
