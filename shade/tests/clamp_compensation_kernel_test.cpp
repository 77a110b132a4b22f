// CLAMPCOMPENSATION (shade/src/render/clamp_compensation.h) against the host's spread it
// replaced (CompensateClampingOnHost), on synthetic corner frames (clamp_compensation_frame.h):
// the same image within float tolerance (max abs difference and relMSE, thresholds below), the
// same compensated luminance, in one window and in several (the first sample and the removed
// sums then come window by window), with every sample split and without (the chromaticity
// rule flips on the whole view's flag), and the same bits on a second run (a gather, no float
// atomics).
#include <gtest/gtest.h>

#include <cmath>

#include "clamp_compensation_frame.h"

namespace ooc {
namespace {

using shade::detail::ClampCompensationResult;

class ClampCompensationKernelTest : public ::testing::Test {
 protected:
  shade::VulkanContext context_;
  shade::DeviceBudget budget_{512u << 20};

  void ExpectMatchesHost(const testing::CompensationFrame& f, std::uint32_t windows) {
    const ClampCompensationResult host =
        shade::detail::CompensateClampingOnHost(f.view, f.accum, f.min_distance);
    const ClampCompensationResult device = testing::RunCompensationKernel(context_, budget_, f, windows);
    ASSERT_TRUE(device.applied);
    ASSERT_EQ(device.rgb.size(), host.rgb.size());
    float largest = 0;
    std::size_t received = 0;
    for (float v : host.rgb) {
      largest = std::max(largest, v);
      received += v > 0;
    }
    ASSERT_GT(received, host.rgb.size() / 10) << "the frame must exercise the spread";
    const testing::ImageDifference d = testing::CompareImages(device.rgb, host.rgb);
    // Float sums in another order and per-sample terms in float rather than double: a few ulps
    // of the largest value; the share test is the host's bit for bit (f64) or within an ulp.
    EXPECT_LE(d.max_abs, 1e-5 * largest) << "largest " << largest << ", windows " << windows;
    EXPECT_LE(d.rel_mse, 1e-10) << "windows " << windows;
    EXPECT_NEAR(device.luminance, host.luminance, 1e-6 * host.luminance);
  }
};

TEST_F(ClampCompensationKernelTest, MatchesTheHostInOneWindow) {
  ExpectMatchesHost(testing::MakeCompensationFrame(64, 48, 1, /*split=*/true), 1);
}

TEST_F(ClampCompensationKernelTest, MatchesTheHostAcrossWindows) {
  // A size that is no multiple of the 8 x 8 tiles nor of the 32-pixel bit words.
  ExpectMatchesHost(testing::MakeCompensationFrame(67, 45, 2, /*split=*/true), 3);
}

TEST_F(ClampCompensationKernelTest, MatchesTheHostWithoutSplitCuts) {
  // Half the samples without split cuts: the whole radiance's chromaticity everywhere, a flag
  // the first window cannot know.
  const testing::CompensationFrame f = testing::MakeCompensationFrame(64, 48, 3, /*split=*/false);
  ExpectMatchesHost(f, 1);
  ExpectMatchesHost(f, 4);
}

TEST_F(ClampCompensationKernelTest, SameBitsOnEveryRunAndConservesEnergy) {
  const testing::CompensationFrame f = testing::MakeCompensationFrame(40, 30, 4, true);
  const ClampCompensationResult a = testing::RunCompensationKernel(context_, budget_, f, 2);
  const ClampCompensationResult b = testing::RunCompensationKernel(context_, budget_, f, 2);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.luminance, b.luminance);
  double added = 0;
  for (std::size_t p = 0; 3 * p < a.rgb.size(); ++p) {
    for (int k = 0; k < 3; ++k) ASSERT_GE(a.rgb[3 * p + k], 0.0f);
    added += 0.2126 * a.rgb[3 * p] + 0.7152 * a.rgb[3 * p + 1] + 0.0722 * a.rgb[3 * p + 2];
  }
  ASSERT_GT(a.luminance, 0.0);
  EXPECT_NEAR(added, a.luminance, 1e-5 * a.luminance);
}

TEST_F(ClampCompensationKernelTest, CountsItsArraysOnTheDevice) {
  const std::uint64_t before = budget_.current_bytes();
  {
    shade::detail::ClampCompensationKernel kernel(context_, budget_, 100, 50);
    const std::uint64_t used = budget_.current_bytes() - before;
    EXPECT_GE(used, 5u * 100 * 50 * 16);
    EXPECT_LE(used,
              shade::detail::ClampCompensationDeviceBytes(100, 50, shade::StorageBufferSlack(context_)));
  }
  EXPECT_EQ(budget_.current_bytes(), before);
}

}  // namespace
}  // namespace ooc
