// Tests of ParseSize and FormatBytes (units.h): suffixes, malformed input, overflow.
#include "ooc/format/units.h"

#include <gtest/gtest.h>

#include "ooc/format/error.h"

namespace ooc {
namespace {

TEST(ParseSize, PlainAndSuffixed) {
  EXPECT_EQ(ParseSize("0", "--x"), 0u);
  EXPECT_EQ(ParseSize("123", "--x"), 123u);
  EXPECT_EQ(ParseSize("123B", "--x"), 123u);
  EXPECT_EQ(ParseSize("64KiB", "--x"), 64u << 10);
  EXPECT_EQ(ParseSize("256MiB", "--x"), 256ull << 20);
  EXPECT_EQ(ParseSize("2GiB", "--x"), 2ull << 30);
  EXPECT_EQ(ParseSize("3TiB", "--x"), 3ull << 40);
  EXPECT_EQ(ParseSize("1k", "--x"), 1024u);
  EXPECT_EQ(ParseSize("1M", "--x"), 1u << 20);
  EXPECT_EQ(ParseSize("1gb", "--x"), 1u << 30);
  EXPECT_EQ(ParseSize("1TB", "--x"), 1ull << 40);
  EXPECT_EQ(ParseSize("18446744073709551615", "--x"), UINT64_MAX);
}

TEST(ParseSize, RejectsMalformedAndOverflowNamingTheFlag) {
  for (const char* bad : {"", "-1", "abc", "1.5GiB", "12 MiB", "1PiB", "MiB", "18446744073709551616",
                          "17179869184GiB", " 1", "1KiBB"}) {
    try {
      ParseSize(bad, "--block-bytes");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadArguments) << bad;
      EXPECT_NE(std::string(e.what()).find("--block-bytes"), std::string::npos) << e.what();
    }
  }
}

TEST(ParseSize, LargestShiftedValues) {
  EXPECT_EQ(ParseSize("16777215TiB", "--x"), 16777215ull << 40);
  EXPECT_THROW(ParseSize("16777216TiB", "--x"), Error);
}

TEST(FormatBytes, Units) {
  EXPECT_EQ(FormatBytes(0), "0 B");
  EXPECT_EQ(FormatBytes(1023), "1023 B");
  EXPECT_EQ(FormatBytes(1536), "1.50 KiB");
  EXPECT_EQ(FormatBytes(3ull << 30), "3.00 GiB");
}

}  // namespace
}  // namespace ooc
