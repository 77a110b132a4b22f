// The shading chunk payload: round trip, its bytes, and what the decoder refuses.
#include "ooc/format/shading_chunk.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

ShadingChunk TwoTriangles() {
  ShadingChunk c;
  c.fields = kShadingCornerNormals;
  c.triangle_count = 2;
  for (int i = 0; i < 18; ++i) c.values.push_back(float(i) * 0.25f - 1.0f);
  return c;
}

TEST(ShadingChunk, RoundTripAndLayout) {
  const ShadingChunk c = TwoTriangles();
  const std::vector<std::byte> b = EncodeShadingChunk(c);
  ASSERT_EQ(b.size(), 16u + 2 * 9 * 4);
  EXPECT_EQ(std::memcmp(b.data(), "SHAD", 4), 0);
  std::uint32_t head[3];
  std::memcpy(head, b.data() + 4, 12);
  EXPECT_EQ(head[0], 2u);                     // triangles
  EXPECT_EQ(head[1], kShadingCornerNormals);  // fields
  EXPECT_EQ(head[2], 9u);                     // floats per record
  const ShadingChunk d = DecodeShadingChunk(b, "here");
  EXPECT_EQ(d.fields, c.fields);
  EXPECT_EQ(d.triangle_count, 2u);
  EXPECT_EQ(d.values, c.values);
  EXPECT_EQ(d.Record(1)[0], c.values[9]);
  EXPECT_EQ(ShadingFieldOffset(kShadingCornerNormals, kShadingCornerNormals), 0u);
  EXPECT_EQ(ShadingRecordFloats(0), 0u);
  // Texture coordinates (bit 1) follow the corner normals: 9 + 6 floats.
  EXPECT_EQ(ShadingRecordFloats(kShadingCornerNormals | kShadingUv), 15u);
  EXPECT_EQ(ShadingFieldOffset(kShadingCornerNormals | kShadingUv, kShadingUv), 9u);
  EXPECT_EQ(ShadingRecordFloats(kShadingUv), 6u);
}

TEST(ShadingChunk, DecoderRefusesWhatDoesNotAddUp) {
  const std::vector<std::byte> good = EncodeShadingChunk(TwoTriangles());
  ExpectError([&] { DecodeShadingChunk(std::span(good.data(), 10), "c"); }, ExitCode::kBadInput,
              {"c: ", "header"});
  ExpectError([&] { DecodeShadingChunk(std::span(good.data(), good.size() - 4), "c"); }, ExitCode::kBadInput,
              {"need 88"});
  std::vector<std::byte> b = good;
  b.push_back(std::byte{0});
  ExpectError([&] { DecodeShadingChunk(b, "c"); }, ExitCode::kBadInput, {"89 bytes"});
  b = good;
  b[0] = std::byte{'X'};
  ExpectError([&] { DecodeShadingChunk(b, "c"); }, ExitCode::kBadInput, {"bad magic"});
  b = good;
  b[8] = std::byte{5};  // fields: normals + an unknown bit 2
  ExpectError([&] { DecodeShadingChunk(b, "c"); }, ExitCode::kUnsupported, {"field bit 2"});
  b = good;
  b[12] = std::byte{8};  // record_floats
  ExpectError([&] { DecodeShadingChunk(b, "c"); }, ExitCode::kBadInput, {"record_floats 8"});
  b = good;
  const float nan = std::nanf("");
  std::memcpy(b.data() + 16 + 4 * 5, &nan, 4);
  ExpectError([&] { DecodeShadingChunk(b, "c"); }, ExitCode::kBadInput, {"byte offset 36", "non-finite"});
}

}  // namespace
}  // namespace ooc
