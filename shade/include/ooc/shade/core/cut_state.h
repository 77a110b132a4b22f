// What a submatrix's state holds between its vertices (`--cut-state`; the formats are in
// shade/shaders/common/shading_layout.glsl):
//   stored      the paper's: its samples' lightcuts, written at its first vertex, with their
//               occluded flags, read by INTEGRATE at its last;
//   recomputed  one occlusion bit per cut entry; SAMPLELIGHTCUTS rebuilds the same cut at every
//               vertex into a scratch buffer shared by all submatrices. 6-16x smaller states for
//               more lightcut kernel time, the same image (docs/strategies.md).
#pragma once

#include <string_view>

namespace ooc::shade {

enum class CutState { kStored, kRecomputed };

// The --cut-state names, each with a line of help. ParseCutState, CutStateName, the error listing
// the names, the CLI's choices and help text, and the test that schemas/*.json enumerate the same
// names all read this table.
struct CutStateChoice {
  CutState value;
  const char* name;
  const char* help;
};
inline constexpr CutStateChoice kCutStateChoices[] = {
    {CutState::kStored, "stored", "its samples' cuts"},
    {CutState::kRecomputed, "recomputed",
     "only occlusion bits, 6-16x smaller; the cut is recomputed at every vertex"},
};

// A name of kCutStateChoices; anything else throws ooc::Error kBadArguments naming --cut-state
// and listing the names.
CutState ParseCutState(std::string_view name);
// The state's name in kCutStateChoices.
const char* CutStateName(CutState state);

}  // namespace ooc::shade
