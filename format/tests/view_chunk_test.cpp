// The view chunk (kView, docs/format.md §1.10): both sample encodings round-trip, the one
// without wo is 12 B per sample smaller and rebuilds wo from the eye, and the decoder rejects
// every truncated prefix and every header that lies about the arrays' size.
#include "ooc/format/view_chunk.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"

namespace ooc {
namespace {

constexpr float kEye[3] = {0.25f, 1.5f, 3.9f};

// `n` samples on a 16 × 16 image seen from kEye, wo toward the eye as prep writes it, and
// three submatrices tiling them.
ViewChunk MakeView(std::uint32_t n, bool omit_wo) {
  ViewChunk v;
  v.width = v.height = 16;
  v.spp = 2;
  v.max_cut_size = 64;
  if (omit_wo) {
    v.omitted_fields = kViewOmitsWo;
    v.eye = {kEye[0], kEye[1], kEye[2]};
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    layout::SurfaceSample s{};
    const float p[3] = {float(i % 7) - 3.0f, float(i % 5) * 0.5f, -float(i % 11) * 0.25f};
    double d[3], len = 0;
    for (int k = 0; k < 3; ++k) {
      s.position[k] = p[k];
      d[k] = double(kEye[k]) - p[k];
      len += d[k] * d[k];
    }
    len = std::sqrt(len);
    for (int k = 0; k < 3; ++k) s.wo[k] = float(d[k] / len);
    s.normal[0] = 0;
    s.normal[1] = (i % 2) ? 1.0f : -1.0f;
    s.normal[2] = 0;
    s.material = (i % 3) | ((i % 4 == 0) ? layout::kSampleBackFace : 0u);
    s.pixel = (i * 37) % (v.width * v.height);
    s.weight = 0.5f;
    v.samples.push_back(s);
  }
  const std::uint32_t a = n / 3, b = 2 * n / 3;
  v.submatrices = {{0, a, 0, 0}, {a, b - a, 1, layout::kLightLeafBit}, {b, n - b, 2, 0}};
  return v;
}

template <class T>
void StoreAt(std::vector<std::byte>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

void ExpectBadInput(std::span<const std::byte> b, const std::string& needle) {
  try {
    DecodeViewChunk(b, "v");
    ADD_FAILURE() << "accepted; wanted: " << needle;
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(ViewChunk, FullEncodingRoundTripsBitForBit) {
  for (std::uint32_t n : {0u, 1u, 5u, 64u, 1000u}) {
    const ViewChunk v = MakeView(n, false);
    const auto bytes = EncodeViewChunk(v);
    const ViewChunk d = DecodeViewChunk(bytes, "v");
    EXPECT_EQ(d.omitted_fields, 0u);
    EXPECT_EQ(d.width, v.width);
    EXPECT_EQ(d.spp, v.spp);
    EXPECT_EQ(d.max_cut_size, v.max_cut_size);
    ASSERT_EQ(d.samples.size(), n);
    if (n) {
      EXPECT_EQ(std::memcmp(d.samples.data(), v.samples.data(), n * sizeof(layout::SurfaceSample)), 0) << n;
    }
    ASSERT_EQ(d.submatrices.size(), 3u);
    EXPECT_EQ(std::memcmp(d.submatrices.data(), v.submatrices.data(), 3 * sizeof(layout::SubmatrixRecord)),
              0);
    EXPECT_EQ(EncodeViewChunk(d), bytes) << n;  // and back to the same bytes
  }
}

TEST(ViewChunk, EncodingWithoutWoRoundTripsAndRebuildsWoFromTheEye) {
  for (std::uint32_t n : {0u, 1u, 5u, 64u, 1000u}) {
    const ViewChunk v = MakeView(n, true);
    const auto bytes = EncodeViewChunk(v);
    const ViewChunk d = DecodeViewChunk(bytes, "v");
    EXPECT_EQ(d.omitted_fields, kViewOmitsWo);
    EXPECT_EQ(d.eye, v.eye);
    ASSERT_EQ(d.samples.size(), n);
    for (std::uint32_t i = 0; i < n; ++i) {
      const auto &a = v.samples[i], &b = d.samples[i];
      // Every stored field exactly; wo rebuilt to within rounding of the direction prep wrote.
      EXPECT_EQ(std::memcmp(&a, &b, 32), 0) << i;
      EXPECT_EQ(a.weight, b.weight) << i;
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.wo[k], b.wo[k], 1e-6f) << i;
    }
    EXPECT_EQ(std::memcmp(d.submatrices.data(), v.submatrices.data(), 3 * sizeof(layout::SubmatrixRecord)),
              0);
    EXPECT_EQ(EncodeViewChunk(d), bytes) << n;
  }
}

TEST(ViewChunk, LeavingOutWoSavesTwelveBytesPerSample) {
  EXPECT_EQ(StoredSampleBytes(0), 48u);
  EXPECT_EQ(StoredSampleBytes(kViewOmitsWo), 36u);
  for (std::uint32_t n : {64u, 640u, 6400u}) {  // multiples of 64: both arrays end on 256 B
    const std::size_t full = EncodeViewChunk(MakeView(n, false)).size();
    const std::size_t compact = EncodeViewChunk(MakeView(n, true)).size();
    EXPECT_EQ(full, 256 + 48 * std::size_t(n) + 3 * 16) << n;
    EXPECT_EQ(full - compact, 12 * std::size_t(n)) << n;
  }
  // Any count: the difference is 12 B per sample up to the 256-byte alignment of the submatrices.
  const std::size_t full = EncodeViewChunk(MakeView(1001, false)).size();
  const std::size_t compact = EncodeViewChunk(MakeView(1001, true)).size();
  EXPECT_LE(full - compact, 12u * 1001 + 256);
  EXPECT_GE(full - compact + 256, 12u * 1001);
  EXPECT_EQ(StoredSampleFields(0),
            (std::vector<std::string>{"position", "material", "normal", "pixel", "wo", "weight"}));
  EXPECT_EQ(StoredSampleFields(kViewOmitsWo),
            (std::vector<std::string>{"position", "material", "normal", "pixel", "weight"}));
}

TEST(ViewChunk, EveryTruncatedPrefixAndEveryExtensionIsRejected) {
  for (bool omit : {false, true}) {
    const auto bytes = EncodeViewChunk(MakeView(21, omit));
    for (std::size_t k = 0; k < bytes.size(); ++k) {
      try {
        DecodeViewChunk(std::span(bytes.data(), k), "v");
        ADD_FAILURE() << "prefix " << k << " accepted (omit " << omit << ")";
      } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::kBadInput) << k;
        // Every message names a byte offset inside the payload.
        EXPECT_NE(std::string(e.what()).find("byte offset"), std::string::npos) << e.what();
      }
    }
    auto longer = bytes;
    longer.push_back(std::byte{0});
    ExpectBadInput(longer, "trailing bytes");
  }
}

TEST(ViewChunk, HeaderThatLiesAboutTheEncodingIsRejected) {
  // 1000 samples: the two encodings differ in size by far more than the alignment.
  auto full = EncodeViewChunk(MakeView(1000, false));
  StoreAt<std::uint32_t>(full, 28, kViewOmitsWo);  // says "no wo" over 48-byte records
  StoreAt<float>(full, 32, 1.0f);
  ExpectBadInput(full, "does not describe the arrays");
  ExpectBadInput(full, "payload byte offset 28");
  auto compact = EncodeViewChunk(MakeView(1000, true));
  StoreAt<std::uint32_t>(compact, 28, 0);  // says "wo stored" over 36-byte records
  ExpectBadInput(compact, "truncated, or omitted_fields 0x0");
  compact = EncodeViewChunk(MakeView(1000, true));
  // Ten samples more than the bytes hold (one more would still end in the alignment padding).
  StoreAt<std::uint32_t>(compact, 16, 1010);
  ExpectBadInput(compact, "payload byte offset 256");
  compact = EncodeViewChunk(MakeView(1000, true));
  StoreAt<std::uint32_t>(compact, 20, 2);  // one submatrix fewer
  ExpectBadInput(compact, "trailing bytes");
}

TEST(ViewChunk, BadFieldsAreRejectedNamingTheSample) {
  auto b = EncodeViewChunk(MakeView(10, true));
  StoreAt<float>(b, 36, std::numeric_limits<float>::quiet_NaN());  // eye.y
  ExpectBadInput(b, "eye at payload byte offset 32 is not finite");
  b = EncodeViewChunk(MakeView(10, true));
  StoreAt<std::uint32_t>(b, 256 + 36 * 3 + 28, 16 * 16);  // sample 3's pixel
  ExpectBadInput(b, "sample 3 at payload byte offset 364: pixel out of range");
  b = EncodeViewChunk(MakeView(10, true));
  StoreAt<float>(b, 256 + 36 * 4 + 32, std::numeric_limits<float>::infinity());  // sample 4's weight
  ExpectBadInput(b, "sample 4 at payload byte offset 400: non-finite field");
  b = EncodeViewChunk(MakeView(10, false));
  StoreAt<float>(b, 256 + 48 * 2 + 36, std::numeric_limits<float>::quiet_NaN());  // sample 2's wo.y
  ExpectBadInput(b, "sample 2 at payload byte offset 352: non-finite field");
  b = EncodeViewChunk(MakeView(10, true));
  const std::size_t subs_at = 256 + 256 * ((36 * 10 + 255) / 256);
  StoreAt<std::uint32_t>(b, subs_at + 16 + 4, 99);  // submatrix 1's sample count
  ExpectBadInput(b, "submatrix 1 at payload byte offset " + std::to_string(subs_at + 16));
  b = EncodeViewChunk(MakeView(10, true));
  StoreAt<std::uint32_t>(b, 0, 0x12345678u);
  ExpectBadInput(b, "bad magic");
  b = EncodeViewChunk(MakeView(10, true));
  StoreAt<std::uint32_t>(b, 12, 0);
  ExpectBadInput(b, "zero width, height or spp");
}

TEST(ViewChunk, UnknownOmittedFieldIsUnsupported) {
  auto b = EncodeViewChunk(MakeView(10, true));
  StoreAt<std::uint32_t>(b, 28, kViewOmitsWo | 4u);
  try {
    DecodeViewChunk(b, "v");
    FAIL() << "accepted an unknown omitted field";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUnsupported);
    EXPECT_NE(std::string(e.what()).find("0x4"), std::string::npos) << e.what();
  }
}

TEST(ViewChunk, SampleAtTheEyeTakesItsNormalAsWo) {
  ViewChunk v = MakeView(3, true);
  for (int k = 0; k < 3; ++k) v.samples[1].position[k] = kEye[k];
  const ViewChunk d = DecodeViewChunk(EncodeViewChunk(v), "v");
  for (int k = 0; k < 3; ++k) EXPECT_EQ(d.samples[1].wo[k], v.samples[1].normal[k]);
}

TEST(ViewChunk, HeaderAloneDecodesAndChecksThePayloadSize) {
  const auto b = EncodeViewChunk(MakeView(100, true));
  const ViewChunkHeader h = DecodeViewChunkHeader(std::span(b).first(kViewHeaderBytes), b.size(), "v");
  EXPECT_EQ(h.sample_count, 100u);
  EXPECT_EQ(h.submatrix_count, 3u);
  EXPECT_EQ(h.omitted_fields, kViewOmitsWo);
  EXPECT_EQ(h.eye[2], kEye[2]);
  EXPECT_THROW(DecodeViewChunkHeader(std::span(b).first(kViewHeaderBytes), b.size() - 16, "v"), Error);
  EXPECT_THROW(DecodeViewChunkHeader(std::span(b).first(kViewHeaderBytes - 1), b.size(), "v"), Error);
}

// A 1.0 view chunk (32-byte header, zeros up to the samples) still reads: its word at offset 28
// was the reserved zero, which now means "every field stored".
TEST(ViewChunk, FormatOnePointZeroChunkStillReads) {
  auto b = EncodeViewChunk(MakeView(64, false));
  for (std::size_t i = 28; i < 256; ++i) EXPECT_EQ(b[i], std::byte{0}) << i;
  EXPECT_EQ(DecodeViewChunk(b, "v").samples.size(), 64u);
}

TEST(ViewChunk, EncoderPreconditionsAreBugs) {
  ViewChunk v = MakeView(3, true);
  v.eye[0] = std::numeric_limits<float>::infinity();
  EXPECT_DEATH(EncodeViewChunk(v), "check failed");
  v = MakeView(3, false);
  v.omitted_fields = 2;
  EXPECT_DEATH(EncodeViewChunk(v), "check failed");
}

// Format 1.1 defines required feature bit 0 for archives with such a view; a writer sets it on
// request and the reader accepts it.
TEST(ViewChunk, ArchiveRequiresTheFeatureBitForViewsWithoutWo) {
  const auto path =
      std::filesystem::temp_directory_path() / ("ooc_view_chunk_test_" + std::to_string(::getpid()) + ".ooc");
  {
    ArchiveWriter w = ArchiveWriter::Create(path);
    w.AddChunk(ChunkKind::kView, 0, EncodeViewChunk(MakeView(10, true)), 10);
    w.RequireFeatures(kFeatureViewOmittedFields);
    w.Finish();
  }
  const ArchiveReader r = ArchiveReader::Open(path);
  EXPECT_EQ(r.header().required_features, kFeatureViewOmittedFields);
  EXPECT_EQ(r.header().version_minor, kArchiveVersionMinor);  // 1.1 defined the bit; later minors keep it
  EXPECT_EQ(DecodeViewChunk(r.ReadChunk(ChunkKind::kView, 0), r.Where(0)).omitted_fields, kViewOmitsWo);
  std::filesystem::remove(path);
}

// Format 1.3: the per-sample texture colours follow the submatrices at the next 256-byte
// boundary (sample_arrays bit 0 at payload offset 44), in either sample encoding.
TEST(ViewChunk, TextureColoursRoundTripAfterTheSubmatrices) {
  for (bool omit_wo : {false, true}) {
    for (std::uint32_t n : {1u, 5u, 1000u}) {
      ViewChunk v = MakeView(n, omit_wo);
      for (std::uint32_t i = 0; i < n; ++i) v.texture_color.push_back(0x80402010u + i);
      const auto bytes = EncodeViewChunk(v);
      const std::size_t record = omit_wo ? kSampleWithoutWoBytes : kFullSampleBytes;
      const std::size_t subs_at = (256 + record * n + 255) / 256 * 256;
      const std::size_t tex_at = (subs_at + 16 * 3 + 255) / 256 * 256;
      ASSERT_EQ(bytes.size(), tex_at + 4 * n);
      std::uint32_t word;
      std::memcpy(&word, bytes.data() + 44, 4);
      EXPECT_EQ(word, kViewTextureColor);
      std::memcpy(&word, bytes.data() + tex_at + 4 * (n - 1), 4);
      EXPECT_EQ(word, 0x80402010u + n - 1);
      const ViewChunk d = DecodeViewChunk(bytes, "v");
      EXPECT_EQ(d.texture_color, v.texture_color);
      EXPECT_EQ(DecodeViewChunkHeader(bytes, bytes.size(), "v").sample_arrays, kViewTextureColor);
      EXPECT_EQ(EncodeViewChunk(d), bytes);
      // Without the array the same view is the 1.2 payload, which ends at the submatrices.
      v.texture_color.clear();
      EXPECT_EQ(EncodeViewChunk(v).size(), subs_at + 16 * 3);
    }
  }
}

TEST(ViewChunk, TextureColoursThatDoNotFitArePayloadErrors) {
  ViewChunk v = MakeView(64, true);
  v.texture_color.assign(64, 0x12345678u);
  const auto bytes = EncodeViewChunk(v);
  for (std::size_t n = 0; n < bytes.size(); ++n)
    EXPECT_THROW(DecodeViewChunk(std::span(bytes.data(), n), "v"), Error) << n;
  ExpectBadInput(std::span(bytes.data(), bytes.size() - 4),
                 "their texture colours of 4 B at payload byte offset");
  // The bit cleared: the array becomes trailing bytes.
  std::vector<std::byte> b = bytes;
  StoreAt<std::uint32_t>(b, 44, 0);
  ExpectBadInput(b, "trailing bytes");
  // A bit this build does not know is a newer writer's array: unsupported, named.
  StoreAt<std::uint32_t>(b, 44, 2);
  try {
    DecodeViewChunk(b, "v");
    ADD_FAILURE() << "accepted an unknown sample array";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUnsupported);
    EXPECT_NE(std::string(e.what()).find("sample_arrays 0x2 at payload byte offset 44"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ooc
