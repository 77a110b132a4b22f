// The archive container: round trip, truncation, corruption, version and flag handling.
#include "ooc/format/archive.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;
using test::TempDir;

template <typename T>
T LoadAt(const std::vector<std::byte>& b, std::size_t off) {
  T v;
  std::memcpy(&v, b.data() + off, sizeof v);
  return v;
}
template <typename T>
void StoreAt(std::vector<std::byte>& b, std::size_t off, T v) {
  std::memcpy(b.data() + off, &v, sizeof v);
}

// Recomputes the index checksum and the header checksum after a test edited the bytes, so
// the reader gets past the checksums to the check under test.
void Reseal(std::vector<std::byte>& b) {
  ArchiveHeader h;
  h.version_major = LoadAt<std::uint16_t>(b, 8);
  h.version_minor = LoadAt<std::uint16_t>(b, 10);
  h.index_entry_count = LoadAt<std::uint32_t>(b, 12);
  h.required_features = LoadAt<std::uint64_t>(b, 16);
  h.optional_features = LoadAt<std::uint64_t>(b, 24);
  h.file_bytes = LoadAt<std::uint64_t>(b, 32);
  h.index_offset = LoadAt<std::uint64_t>(b, 40);
  if (h.index_offset <= b.size())
    h.index_checksum = Checksum64(std::span<const std::byte>(b).subspan(std::size_t(h.index_offset)));
  const std::vector<std::byte> head = EncodeArchiveHeader(h);
  std::memcpy(b.data(), head.data(), head.size());
}

class ArchiveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = dir_ / "small.ooc";
    test::WriteSmallArchive(path_);
    bytes_ = test::ReadBytes(path_);
    ASSERT_GT(bytes_.size(), 5 * kChunkAlignment);
  }
  std::size_t EntryOffset(std::size_t i) const {
    return std::size_t(LoadAt<std::uint64_t>(bytes_, 40)) + i * kChunkEntryBytes;
  }
  TempDir dir_;
  std::filesystem::path path_;
  std::vector<std::byte> bytes_;
};

TEST_F(ArchiveTest, RoundTripThroughFile) {
  const ArchiveReader r = ArchiveReader::Open(path_);
  EXPECT_EQ(r.header().version_major, kArchiveVersionMajor);
  EXPECT_EQ(r.header().version_minor, kArchiveVersionMinor);
  EXPECT_EQ(r.file_bytes(), bytes_.size());
  ASSERT_EQ(r.chunk_count(), 5u);
  const ChunkKind kinds[] = {ChunkKind::kMaterials, ChunkKind::kGeometry, ChunkKind::kLights,
                             ChunkKind::kView, ChunkKind::kManifest};
  for (std::size_t i = 0; i < 5; ++i) {
    const ChunkEntry& e = r.entry(i);
    EXPECT_EQ(e.kind, kinds[i]);
    EXPECT_EQ(e.payload_offset() % kChunkAlignment, 0u);
    EXPECT_EQ(e.header_offset() + kChunkHeaderBytes, e.payload_offset());
    EXPECT_EQ(e.descriptor.bits() & Descriptor::kStateMask, 0u);
    EXPECT_EQ(r.Find(e.kind, e.id), i);
    EXPECT_EQ(r.PayloadOffset(i), e.payload_offset());
    EXPECT_EQ(r.PayloadBytes(i), e.payload_bytes);
  }
  EXPECT_FALSE(r.Find(ChunkKind::kGeometry, 1).has_value());
  EXPECT_EQ(r.FindAll(ChunkKind::kGeometry), std::vector<std::size_t>{1});

  const GeometryChunk g = DecodeGeometryChunk(r.ReadChunk(ChunkKind::kGeometry, 0), r.Where(1));
  const GeometryChunk want = test::MakeGeometry(2);
  ASSERT_EQ(g.triangles.size(), 2u);
  EXPECT_EQ(std::memcmp(g.triangles.data(), want.triangles.data(), 2 * sizeof(layout::Triangle)), 0);
  EXPECT_EQ(r.entry(1).item_count, 2u);
  EXPECT_EQ(r.entry(1).bounds, want.bounds);
  const LightTree lt = DecodeLightTree(r.ReadChunk(2), r.Where(2));
  EXPECT_EQ(lt.leaf_count(), 3u);
  EXPECT_EQ(lt.leaf_energy, test::MakeLightTree(3).leaf_energy);
  const std::vector<std::byte> view = r.ReadChunk(3);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(view.data()), view.size()), "opaque view payload");
  EXPECT_EQ(ReadManifest(r)["views"][0]["name"], "main");
  ExpectError([&] { r.ReadChunk(ChunkKind::kLightBlock, 7); }, ExitCode::kBadInput,
              {"no light_block chunk with id 7"});

  // The same through FromMemory.
  const ArchiveReader m = ArchiveReader::FromMemory(bytes_, "mem");
  ASSERT_EQ(m.chunk_count(), 5u);
  for (std::size_t i = 0; i < 5; ++i) EXPECT_EQ(m.ReadChunk(i), r.ReadChunk(i));
}

TEST_F(ArchiveTest, IoThreadApiReadsPayloadsItself) {
  const ArchiveReader r = ArchiveReader::Open(path_);
  const int fd = ::open(path_.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  for (std::size_t i = 0; i < r.chunk_count(); ++i) {
    std::vector<std::byte> buf(std::size_t(r.PayloadBytes(i)));
    ASSERT_EQ(::pread(fd, buf.data(), buf.size(), off_t(r.PayloadOffset(i))), ssize_t(buf.size()));
    EXPECT_NO_THROW(r.VerifyPayload(i, buf));
    if (!buf.empty()) {
      buf[0] ^= std::byte{1};
      ExpectError([&] { r.VerifyPayload(i, buf); }, ExitCode::kBadInput, {"checksum mismatch"});
      buf.pop_back();
      ExpectError([&] { r.VerifyPayload(i, buf); }, ExitCode::kBadInput, {"the index says"});
    }
    std::vector<std::byte> into(std::size_t(r.PayloadBytes(i)));
    r.ReadChunkInto(i, into);
    EXPECT_EQ(into, r.ReadChunk(i));
  }
  ::close(fd);
}

TEST_F(ArchiveTest, EveryTruncatedPrefixIsRejected) {
  for (std::size_t n = 0; n < bytes_.size(); ++n) {
    const std::span<const std::byte> prefix(bytes_.data(), n);
    try {
      const ArchiveReader r = ArchiveReader::FromMemory(prefix, "prefix");
      for (std::size_t i = 0; i < r.chunk_count(); ++i) r.ReadChunk(i);
      ADD_FAILURE() << "prefix of " << n << " bytes accepted";
    } catch (const Error& e) {
      ASSERT_EQ(e.code(), ExitCode::kBadInput) << n << ": " << e.what();
    }
  }
  ExpectError([&] { ArchiveReader::FromMemory(std::span(bytes_.data(), 100)); }, ExitCode::kBadInput,
              {"truncated", std::to_string(bytes_.size())});
  ExpectError([&] { ArchiveReader::FromMemory(std::span(bytes_.data(), 10)); }, ExitCode::kBadInput,
              {"smaller than the 64-byte archive header"});
}

TEST_F(ArchiveTest, FlippedPayloadByteNamesChunkAndOffset) {
  const ArchiveReader clean = ArchiveReader::FromMemory(bytes_);
  for (std::size_t i = 0; i < clean.chunk_count(); ++i) {
    const ChunkEntry& e = clean.entry(i);
    ASSERT_GT(e.payload_bytes, 0u);
    for (const std::uint64_t at : {std::uint64_t{0}, e.payload_bytes / 2, e.payload_bytes - 1}) {
      std::vector<std::byte> bad = bytes_;
      bad[std::size_t(e.payload_offset() + at)] ^= std::byte{0x10};
      const ArchiveReader r = ArchiveReader::FromMemory(bad, "bad.ooc");  // index and headers intact
      const std::string want = "bad.ooc: chunk " + std::to_string(e.id) + " (" + ChunkKindName(e.kind) +
                               ") at byte offset " + std::to_string(e.header_offset()) +
                               ": checksum mismatch";
      ExpectError([&] { r.ReadChunk(i); }, ExitCode::kBadInput, {want});
      for (std::size_t j = 0; j < r.chunk_count(); ++j) {
        if (j == i) continue;
        EXPECT_NO_THROW(r.ReadChunk(j));
      }
    }
  }
}

// Every byte that carries meaning (headers, payloads, index) is covered by a check; only the
// zero padding between them is not.
TEST_F(ArchiveTest, EveryMeaningfulFlippedByteIsCaught) {
  const ArchiveReader clean = ArchiveReader::FromMemory(bytes_);
  std::vector<bool> meaningful(bytes_.size(), false);
  for (std::size_t k = 0; k < kArchiveHeaderBytes; ++k) meaningful[k] = true;
  for (const ChunkEntry& e : clean.entries())
    for (std::uint64_t k = e.header_offset(); k < e.payload_offset() + e.payload_bytes; ++k)
      meaningful[std::size_t(k)] = true;
  for (std::uint64_t k = clean.header().index_offset; k < bytes_.size(); ++k)
    meaningful[std::size_t(k)] = true;
  std::size_t checked = 0;
  for (std::size_t pos = 0; pos < bytes_.size(); ++pos) {
    if (!meaningful[pos]) continue;
    std::vector<std::byte> bad = bytes_;
    bad[pos] ^= std::byte{0x01};
    bool caught = false;
    try {
      const ArchiveReader r = ArchiveReader::FromMemory(bad);
      for (std::size_t i = 0; i < r.chunk_count(); ++i) r.ReadChunk(i);
    } catch (const Error&) {
      caught = true;
    }
    ASSERT_TRUE(caught) << "flipped byte at offset " << pos << " not caught";
    ++checked;
  }
  EXPECT_GT(checked, 600u);
}

TEST_F(ArchiveTest, NewerMajorVersionIsUnsupported) {
  std::vector<std::byte> b = bytes_;
  StoreAt<std::uint16_t>(b, 8, kArchiveVersionMajor + 1);
  StoreAt<std::uint16_t>(b, 10, 3);
  Reseal(b);
  ExpectError([&] { ArchiveReader::FromMemory(b, "new.ooc"); }, ExitCode::kUnsupported,
              {"new.ooc: archive format version 2.3 is newer than this build (max 1." +
               std::to_string(kArchiveVersionMinor) + ")"});
  // Even when the rest of the header means something else to the newer version.
  StoreAt<std::uint64_t>(b, 56, 0);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kUnsupported, {"newer than this build"});
  StoreAt<std::uint16_t>(b, 8, 0);
  Reseal(b);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kUnsupported, {"0.3"});
}

TEST_F(ArchiveTest, NewerMinorVersionIsAccepted) {
  std::vector<std::byte> b = bytes_;
  StoreAt<std::uint16_t>(b, 10, kArchiveVersionMinor + 7);
  Reseal(b);
  const ArchiveReader r = ArchiveReader::FromMemory(b);
  EXPECT_EQ(r.header().version_minor, kArchiveVersionMinor + 7);
  EXPECT_EQ(r.chunk_count(), 5u);
}

TEST_F(ArchiveTest, UnknownRequiredFlagIsUnsupported) {
  // Bit 0 is format 1.1's kFeatureViewOmittedFields, bit 1 format 1.3's kFeatureViewTextureColor:
  // known, so accepted.
  for (std::uint64_t known : {kFeatureViewOmittedFields, kFeatureViewTextureColor}) {
    std::vector<std::byte> b = bytes_;
    StoreAt<std::uint64_t>(b, 16, known);
    Reseal(b);
    EXPECT_EQ(ArchiveReader::FromMemory(b).header().required_features, known);
  }
  // Bit 2 is format 1.4's kFeatureViewBlockFirst, bit 3 format 1.5's kFeatureCompactLightBlocks.
  for (std::uint64_t known : {kFeatureViewBlockFirst, kFeatureCompactLightBlocks}) {
    std::vector<std::byte> b = bytes_;
    StoreAt<std::uint64_t>(b, 16, known);
    Reseal(b);
    EXPECT_EQ(ArchiveReader::FromMemory(b).header().required_features, known);
  }
  for (int bit : {4, 5, 63}) {
    std::vector<std::byte> b = bytes_;
    StoreAt<std::uint64_t>(b, 16, std::uint64_t{1} << bit);
    Reseal(b);
    ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kUnsupported,
                {"requires feature flag bit " + std::to_string(bit) + " "});
  }
}

TEST_F(ArchiveTest, UnknownOptionalFlagIsAccepted) {
  std::vector<std::byte> b = bytes_;
  StoreAt<std::uint64_t>(b, 24, 0x8000000000000011ull);
  Reseal(b);
  const ArchiveReader r = ArchiveReader::FromMemory(b);
  EXPECT_EQ(r.header().optional_features, 0x8000000000000011ull);
  for (std::size_t i = 0; i < r.chunk_count(); ++i) EXPECT_NO_THROW(r.ReadChunk(i));
}

TEST_F(ArchiveTest, HeaderAndIndexChecksums) {
  std::vector<std::byte> b = bytes_;
  b[33] ^= std::byte{1};  // file size, header checksum not updated
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput,
              {"archive header checksum mismatch"});
  b = bytes_;
  b[EntryOffset(1) + 24] ^= std::byte{1};  // payload bytes of entry 1
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"index checksum mismatch"});
  b = bytes_;
  std::memcpy(b.data(), "OOCARCX", 7);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"bad magic"});
}

// Before format 1.4 a longer file is corrupt; from 1.4 on the bytes after file_bytes are an
// append that has not committed, which the reader ignores.
TEST_F(ArchiveTest, TrailingBytesRejectedBeforeOnePointFourIgnoredFrom) {
  std::vector<std::byte> b = bytes_;
  b.insert(b.end(), 5000, std::byte{0x5a});
  const ArchiveReader r = ArchiveReader::FromMemory(b);
  EXPECT_EQ(r.file_bytes(), bytes_.size());
  EXPECT_EQ(r.chunk_count(), 5u);
  for (std::size_t i = 0; i < r.chunk_count(); ++i) EXPECT_NO_THROW(r.ReadChunk(i));
  std::vector<std::byte> old = bytes_;
  StoreAt<std::uint16_t>(old, 10, 3);  // version 1.3
  Reseal(old);
  EXPECT_NO_THROW(ArchiveReader::FromMemory(old));
  old.insert(old.end(), 5000, std::byte{0x5a});
  ExpectError([&] { ArchiveReader::FromMemory(old); }, ExitCode::kBadInput,
              {"5000 unexpected trailing bytes"});
}

TEST_F(ArchiveTest, DescriptorStateBitsOnDiskRejected) {
  for (int bit = 56; bit < 64; ++bit) {
    std::vector<std::byte> b = bytes_;
    const std::size_t at = EntryOffset(2) + 16;
    StoreAt<std::uint64_t>(b, at, LoadAt<std::uint64_t>(b, at) | (std::uint64_t{1} << bit));
    Reseal(b);
    ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput,
                {"index entry 2", "must be 0 on disk"});
  }
}

TEST_F(ArchiveTest, BadEntriesRejected) {
  const ArchiveReader clean = ArchiveReader::FromMemory(bytes_);
  auto with_entry = [&](std::size_t i, std::size_t field, std::uint64_t value, bool is32 = false) {
    std::vector<std::byte> b = bytes_;
    if (is32)
      StoreAt<std::uint32_t>(b, EntryOffset(i) + field, std::uint32_t(value));
    else
      StoreAt<std::uint64_t>(b, EntryOffset(i) + field, value);
    Reseal(b);
    return b;
  };
  const ChunkEntry& e1 = clean.entry(1);
  // Misaligned chunk address.
  auto b = with_entry(1, 16, e1.header_offset() + 8);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"not 4 KiB-aligned"});
  // Chunk overlapping the previous one.
  b = with_entry(1, 16, clean.entry(0).header_offset());
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"overlaps"});
  // Payload running into the index; and a size that would wrap.
  b = with_entry(4, 24, clean.header().index_offset);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"runs past the index"});
  b = with_entry(4, 24, ~std::uint64_t{0} - 100);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"runs past the index"});
  // Address beyond the file.
  b = with_entry(4, 16, Descriptor::kMaxAddress - 63);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"outside the chunk area"});
  // Index and chunk header disagree.
  b = with_entry(1, 32, e1.item_count + 1);
  ExpectError(
      [&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput,
      {"chunk 0 (geometry) at byte offset " + std::to_string(e1.header_offset()), "disagrees", "item count"});
  b = with_entry(1, 40, e1.checksum ^ 1);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"disagrees", "(checksum)"});
  // Unknown chunk flags.
  b = with_entry(1, 4, 1, true);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"unknown chunk flags"});
  // NaN bounds.
  b = with_entry(1, 48, 0x7FC00000u, true);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"NaN"});
  // Duplicate (kind, id): make chunk 3 (view) claim to be a geometry chunk 0, header too.
  b = with_entry(3, 0, std::uint32_t(ChunkKind::kGeometry), true);
  StoreAt<std::uint32_t>(b, std::size_t(clean.entry(3).header_offset()) + 4,
                         std::uint32_t(ChunkKind::kGeometry));
  Reseal(b);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"duplicate chunk"});
  // Bad chunk header magic.
  b = bytes_;
  b[std::size_t(e1.header_offset())] = std::byte{'X'};
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"bad chunk header magic"});
  // Index count that does not match the index size.
  b = bytes_;
  StoreAt<std::uint32_t>(b, 12, 6);
  Reseal(b);
  ExpectError([&] { ArchiveReader::FromMemory(b); }, ExitCode::kBadInput, {"not 6 entries"});
}

TEST_F(ArchiveTest, UnknownChunkKindIsReadable) {
  std::vector<std::byte> b = bytes_;
  const ArchiveReader clean = ArchiveReader::FromMemory(bytes_);
  StoreAt<std::uint32_t>(b, EntryOffset(3), 77);
  StoreAt<std::uint32_t>(b, std::size_t(clean.entry(3).header_offset()) + 4, 77);
  Reseal(b);
  const ArchiveReader r = ArchiveReader::FromMemory(b);
  EXPECT_EQ(ChunkKindName(r.entry(3).kind), "kind_77");
  EXPECT_FALSE(IsKnownChunkKind(r.entry(3).kind));
  EXPECT_NO_THROW(r.ReadChunk(3));
}

TEST(ArchiveWriter, UnfinishedWriterLeavesNoFile) {
  TempDir dir;
  const auto path = dir / "a.ooc";
  std::filesystem::path temp;
  {
    ArchiveWriter w = ArchiveWriter::Create(path);
    temp = w.temp_path();
    EXPECT_EQ(temp.string(), path.string() + ".tmp-" + std::to_string(::getpid()));
    const std::byte data[100] = {};
    w.AddChunk(ChunkKind::kView, 1, data, 1);
    EXPECT_TRUE(std::filesystem::exists(temp));
    EXPECT_FALSE(std::filesystem::exists(path));
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(temp));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(ArchiveWriter, FinishRenamesAndMovedWriterStillFinishes) {
  TempDir dir;
  const auto path = dir / "b.ooc";
  ArchiveWriter a = ArchiveWriter::Create(path);
  const std::byte data[5000] = {std::byte{7}};
  const ChunkEntry e0 = a.AddChunk(ChunkKind::kView, 1, data, 1);
  ArchiveWriter w = std::move(a);
  const ChunkEntry e1 = w.AddChunk(ChunkKind::kView, 2, std::span(data, 0), 0);  // empty payload
  const ChunkEntry e2 = w.AddChunk(ChunkKind::kView, 3, std::span(data, 4032), 0);
  EXPECT_EQ(e0.payload_offset(), 4096u);
  EXPECT_EQ(e1.payload_offset(), 3 * 4096u);  // 4096 + 5000 = 9096, + 64 -> 12288
  EXPECT_EQ(e2.payload_offset(), 4 * 4096u);
  w.Finish();
  EXPECT_TRUE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(w.temp_path()));
  const ArchiveReader r = ArchiveReader::Open(path);
  ASSERT_EQ(r.chunk_count(), 3u);
  EXPECT_TRUE(r.ReadChunk(1).empty());
  EXPECT_EQ(r.ReadChunk(0)[0], std::byte{7});
  EXPECT_EQ(r.header().index_offset % kChunkAlignment, 0u);
}

TEST(ArchiveWriter, EmptyArchiveRoundTrips) {
  TempDir dir;
  const auto path = dir / "empty.ooc";
  ArchiveWriter w = ArchiveWriter::Create(path);
  w.Finish();
  const ArchiveReader r = ArchiveReader::Open(path);
  EXPECT_EQ(r.chunk_count(), 0u);
  EXPECT_EQ(r.file_bytes(), kChunkAlignment);
  ExpectError([&] { ReadManifest(r); }, ExitCode::kBadInput, {"no manifest chunk"});
}

TEST(ArchiveWriter, UnwritablePathIsWriteFailure) {
  ExpectError([] { ArchiveWriter::Create("/nonexistent-dir/x.ooc"); }, ExitCode::kWriteFailure,
              {"/nonexistent-dir/x.ooc.tmp-", "No such file or directory"});
}

TEST(ArchiveWriter, DuplicateChunkIsABug) {
  TempDir dir;
  EXPECT_DEATH(
      {
        ArchiveWriter w = ArchiveWriter::Create(dir / "d.ooc");
        w.AddChunk(ChunkKind::kView, 1, {}, 0);
        w.AddChunk(ChunkKind::kView, 1, {}, 0);
      },
      "check failed");
}

TEST(ArchiveReader, MissingFileAndDirectory) {
  ExpectError([] { ArchiveReader::Open("/nonexistent/x.ooc"); }, ExitCode::kBadInput,
              {"/nonexistent/x.ooc: cannot open archive"});
  ExpectError([] { ArchiveReader::Open("/tmp"); }, ExitCode::kBadInput, {"not a regular file"});
}

TEST(ArchiveHeader, EncodeDecodeRoundTrip) {
  ArchiveHeader h;
  h.index_entry_count = 2;
  h.index_offset = 8192;
  h.file_bytes = 8192 + 2 * kChunkEntryBytes;
  h.optional_features = 4;
  h.index_checksum = 0x1234;
  const std::vector<std::byte> b = EncodeArchiveHeader(h);
  ASSERT_EQ(b.size(), 64u);
  EXPECT_EQ(std::memcmp(b.data(), "OOCARCH\0", 8), 0);
  const ArchiveHeader d = DecodeArchiveHeader(b, h.file_bytes, "h");
  EXPECT_EQ(d.index_offset, 8192u);
  EXPECT_EQ(d.index_entry_count, 2u);
  EXPECT_EQ(d.optional_features, 4u);
  EXPECT_EQ(d.index_checksum, 0x1234u);
  EXPECT_EQ(d.header_checksum, Checksum64(std::span(b).first(56)));
  ExpectError([&] { DecodeArchiveHeader(b, h.file_bytes - 1, "h"); }, ExitCode::kBadInput, {"truncated"});
}

TEST(ChunkKind, Names) {
  EXPECT_EQ(ChunkKindName(ChunkKind::kManifest), "manifest");
  EXPECT_EQ(ChunkKindName(ChunkKind::kTopLevelLightTree), "top_level_light_tree");
  EXPECT_EQ(ChunkKindName(ChunkKind::kLightBlock), "light_block");
  EXPECT_EQ(ChunkKindName(ChunkKind(0)), "kind_0");
  EXPECT_EQ(ChunkKindName(ChunkKind::kTexture), "texture");
  EXPECT_EQ(ChunkKindName(ChunkKind::kMaterialTextures), "material_textures");
  EXPECT_EQ(ChunkKindName(ChunkKind(13)), "kind_13");
  EXPECT_TRUE(IsKnownChunkKind(ChunkKind::kMeshBlock));
  EXPECT_TRUE(IsKnownChunkKind(ChunkKind::kMaterialTextures));
  EXPECT_EQ(ChunkKindName(ChunkKind::kShading), "shading");
  EXPECT_TRUE(IsKnownChunkKind(ChunkKind::kShading));
  EXPECT_FALSE(IsKnownChunkKind(ChunkKind(13)));
}

}  // namespace
}  // namespace ooc
