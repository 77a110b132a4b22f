// The per-pass state (vulkan_shading_backend.h): one 16- or 32-bit entry per cut entry per sample, as
// many entries as the pass can use.
#include <gtest/gtest.h>

#include "ooc/format/error.h"
#include "ooc/shade/core/cut_state.h"
#include "ooc/shade/shading/vulkan_shading_backend.h"

namespace ooc::shade {
namespace {

TEST(PassState, LightcutCapacityIsTheLightBlocksLeavesUpToMaxCut) {
  // Narrow entries: rounded up to even, whole words per sample.
  EXPECT_EQ(PassCutCapacity(false, 0, 3, 64, 2), 4u);  // a cut of a 3-VPL tree has at most 3 nodes
  EXPECT_EQ(PassCutCapacity(false, 0, 64, 64, 2), 64u);
  EXPECT_EQ(PassCutCapacity(false, 0, 5000, 64, 2), 64u);
  EXPECT_EQ(PassCutCapacity(false, 0, 5000, 33, 2), 34u);
  EXPECT_EQ(PassCutCapacity(false, 0, 0, 64, 2), 2u);  // an empty tree still gets its kNoLight entry
  // 32-bit entries: as many as the cut can have.
  EXPECT_EQ(PassCutCapacity(false, 0, 3, 64, 4), 3u);
  EXPECT_EQ(PassCutCapacity(false, 0, 20000, 33, 4), 33u);
  EXPECT_EQ(PassCutCapacity(false, 0, 0, 64, 4), 1u);
}

TEST(PassState, ExactCapacityIsThePassesLeaves) {
  EXPECT_EQ(PassCutCapacity(true, 17, 5000, 64, 2), 18u);
  EXPECT_EQ(PassCutCapacity(true, 17, 20000, 64, 4), 17u);
  EXPECT_EQ(PassCutCapacity(true, 64, 5000, 64, 2), 64u);
  EXPECT_EQ(PassCutCapacity(true, 0, 0, 64, 2), 2u);
}

TEST(PassState, NarrowEntriesUpTo16384Leaves) {
  EXPECT_EQ(CutEntryBytes(0), 2u);
  EXPECT_EQ(CutEntryBytes(16384), 2u);  // indices 0 .. 16383 fit 14 bits
  EXPECT_EQ(CutEntryBytes(16385), 4u);
}

TEST(PassState, EntriesTimesTheirBytesPlusOneBuffersSlack) {
  EXPECT_EQ(PassStateBytes(10, 3, 4, 0), 120u);
  EXPECT_EQ(PassStateBytes(10, 4, 2, 0), 80u);
  EXPECT_EQ(PassStateBytes(10, 3, 4, 256), 376u);
  EXPECT_EQ(PassStateBytes(0, 64, 2, 256), 256u);
}

TEST(PassState, RecomputedCutsKeepOneBitPerEntryInWholeWords) {
  EXPECT_EQ(CutBitsStateBytes(10, 12, 0), 40u);  // 12 bits: one word per sample
  EXPECT_EQ(CutBitsStateBytes(10, 32, 0), 40u);
  EXPECT_EQ(CutBitsStateBytes(10, 33, 0), 80u);  // 33 bits: two
  EXPECT_EQ(CutBitsStateBytes(10, 64, 64), 144u);
  EXPECT_EQ(CutBitsStateBytes(0, 64, 64), 64u);
}

TEST(PassState, CutStateNames) {
  EXPECT_EQ(ParseCutState("stored"), CutState::kStored);
  EXPECT_EQ(ParseCutState("recomputed"), CutState::kRecomputed);
  EXPECT_STREQ(CutStateName(CutState::kRecomputed), "recomputed");
  try {
    ParseCutState("bits");
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
    EXPECT_NE(std::string(e.what()).find("--cut-state"), std::string::npos);
  }
}

}  // namespace
}  // namespace ooc::shade
