// --cut-state names (cut_state.h).
#include "ooc/shade/core/cut_state.h"

#include <string>

#include "ooc/format/error.h"

namespace ooc::shade {

CutState ParseCutState(std::string_view name) {
  std::string expected;
  for (std::size_t i = 0; i < std::size(kCutStateChoices); ++i) {
    if (name == kCutStateChoices[i].name) return kCutStateChoices[i].value;
    expected += std::string(i == 0                                 ? ""
                            : i + 1 == std::size(kCutStateChoices) ? " or "
                                                                   : ", ") +
                kCutStateChoices[i].name;
  }
  ThrowBadArguments("--cut-state '" + std::string(name) + "': unknown; expected " + expected);
}

const char* CutStateName(CutState state) {
  for (const CutStateChoice& c : kCutStateChoices)
    if (c.value == state) return c.name;
  return "unknown";
}

}  // namespace ooc::shade
