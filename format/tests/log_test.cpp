// The progress line's percentage, elapsed time and ETA (log.h).
#include "ooc/format/log.h"

#include <gtest/gtest.h>

#include <string>

namespace ooc {
namespace {

TEST(ProgressLine, EtaIsTheRemainingWorkAtTheRateSoFar) {
  // A tenth done in 100 s: 900 s left.
  const std::string line = ProgressLine("shading", 10, 100, 100.0);
  EXPECT_NE(line.find(" 10.0%"), std::string::npos) << line;
  EXPECT_NE(line.find("1:40 elapsed, ETA 15:00"), std::string::npos) << line;
  EXPECT_EQ(line.rfind("shading ", 0), 0u) << line;
}

TEST(ProgressLine, HoursAndTheStartAndEnd) {
  // 1 of 1,000 in 10 s: 9,990 s = 2:46:30 left.
  EXPECT_NE(ProgressLine("sbvh", 1, 1000, 10.0).find("0:10 elapsed, ETA 2:46:30"), std::string::npos);
  // Nothing done yet: no ETA; all done: none left; an empty step counts as done.
  EXPECT_NE(ProgressLine("x", 0, 50, 3.0).find("0:03 elapsed, ETA --:--"), std::string::npos);
  EXPECT_NE(ProgressLine("x", 50, 50, 3725.0).find("100.0%  1:02:05 elapsed, ETA 0:00"), std::string::npos);
  EXPECT_NE(ProgressLine("x", 0, 0, 0.0).find("100.0%"), std::string::npos);
}

}  // namespace
}  // namespace ooc
