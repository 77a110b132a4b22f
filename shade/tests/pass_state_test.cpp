// The per-pass state (shading_backend.h): one word per cut entry per sample, as many entries as
// the pass can use.
#include <gtest/gtest.h>

#include "ooc/shade/shading_backend.h"

namespace ooc::shade {
namespace {

TEST(PassState, LightcutCapacityIsTheLightBlocksLeavesUpToMaxCut) {
  EXPECT_EQ(PassCutCapacity(false, 0, 3, 64), 3u);    // a cut of a 3-VPL tree has at most 3 nodes
  EXPECT_EQ(PassCutCapacity(false, 0, 64, 64), 64u);
  EXPECT_EQ(PassCutCapacity(false, 0, 5000, 64), 64u);
  EXPECT_EQ(PassCutCapacity(false, 0, 0, 64), 1u);    // an empty tree still gets its kNoLight word
}

TEST(PassState, ExactCapacityIsThePassesLeaves) {
  EXPECT_EQ(PassCutCapacity(true, 17, 5000, 64), 17u);
  EXPECT_EQ(PassCutCapacity(true, 64, 5000, 64), 64u);
  EXPECT_EQ(PassCutCapacity(true, 0, 0, 64), 1u);
}

TEST(PassState, OneWordPerEntryPlusOneBuffersSlack) {
  EXPECT_EQ(PassStateBytes(10, 3, 0), 120u);
  EXPECT_EQ(PassStateBytes(10, 3, 256), 376u);
  EXPECT_EQ(PassStateBytes(0, 64, 256), 256u);
}

}  // namespace
}  // namespace ooc::shade
