// What a submatrix's state holds between its vertices (`--cut-state`; the formats are in
// shade/shaders/common/shading_layout.glsl):
//   stored      the seed's: its samples' lightcuts, written at its first vertex, with their
//               occluded flags, read by INTEGRATE at its last;
//   recomputed  one occlusion bit per cut entry; SAMPLELIGHTCUTS rebuilds the same cut at every
//               vertex into a scratch buffer shared by all submatrices. 6-16x smaller states for
//               more lightcut kernel time, the same image (docs/strategies.md).
#pragma once

#include <string_view>

namespace ooc::shade {

enum class CutState { kStored, kRecomputed };

// "stored" or "recomputed"; anything else throws ooc::Error kBadArguments naming --cut-state.
CutState ParseCutState(std::string_view name);
const char* CutStateName(CutState state);

}  // namespace ooc::shade
