// Appending to a finished archive in place (ArchiveWriter::OpenForAppend): the old chunks keep
// their bytes and offsets, readers of the old header keep reading, and an append that stops
// before its header write (an error, or a crash) leaves the old archive as it was.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>

#include "ooc/format/archive.h"
#include "ooc/format/manifest.h"
#include "test_data.h"

namespace ooc {
namespace {

using test::ExpectError;

std::vector<std::byte> Bytes(const char* text) {
  const std::string s(text);
  std::vector<std::byte> b(s.size());
  std::memcpy(b.data(), s.data(), s.size());
  return b;
}

class AppendTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = dir_ / "a.ooc";
    test::WriteSmallArchive(path_);
    before_ = test::ReadBytes(path_);
  }
  // Appends a second view chunk and a new manifest naming it, as `ooc-prep view` does.
  void AppendView(ArchiveWriter& w) {
    w.AddChunk(ChunkKind::kView, 1, Bytes("second view"), 3);
    nlohmann::json m = test::MakeManifest();
    m["views"].push_back(m["views"][0]);
    m["views"][1]["name"] = "side";
    m["views"][1]["view_chunk"] = 1;
    ASSERT_TRUE(w.RemoveChunk(ChunkKind::kManifest, 0));
    w.AddChunk(ChunkKind::kManifest, 0, EncodeManifest(m), 0);
  }
  test::TempDir dir_;
  std::filesystem::path path_;
  std::vector<std::byte> before_;
};

TEST_F(AppendTest, NewChunksFollowTheOldOnesWhichKeepTheirBytes) {
  const ArchiveReader old_reader = ArchiveReader::Open(path_);  // holds the old header
  {
    ArchiveWriter w = ArchiveWriter::OpenForAppend(path_);
    EXPECT_TRUE(w.appending());
    EXPECT_EQ(w.entries().size(), 5u);
    AppendView(w);
    w.Finish();
    EXPECT_TRUE(w.committed());
  }
  const std::vector<std::byte> after = test::ReadBytes(path_);
  ASSERT_GT(after.size(), before_.size());
  // Everything after the header is the old file, byte for byte (its old index too); the header
  // is the only byte range rewritten.
  EXPECT_TRUE(
      std::equal(before_.begin() + kArchiveHeaderBytes, before_.end(), after.begin() + kArchiveHeaderBytes));
  const ArchiveReader r = ArchiveReader::Open(path_);
  EXPECT_EQ(r.header().version_minor, kArchiveVersionMinor);
  ASSERT_EQ(r.chunk_count(), 6u);  // the old manifest left the index, a view and a manifest came
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r.entry(i).header_offset(), old_reader.entry(i).header_offset()) << i;
    EXPECT_EQ(r.ReadChunk(i), old_reader.ReadChunk(i)) << i;
  }
  const auto view = r.Find(ChunkKind::kView, 1);
  ASSERT_TRUE(view);
  EXPECT_EQ(r.ReadChunk(*view), Bytes("second view"));
  EXPECT_EQ(ManifestViews(ReadManifest(r)).size(), 2u);
  // The reader opened before the append still reads the old archive through its header.
  EXPECT_EQ(ManifestViews(ReadManifest(old_reader)).size(), 1u);
}

TEST_F(AppendTest, AnAppendThatFailsBeforeItsHeaderLeavesTheOldArchive) {
  {
    ArchiveWriter w = ArchiveWriter::OpenForAppend(path_);
    AppendView(w);
    // Destroyed unfinished (an error was thrown): the file is cut back to the old archive.
  }
  EXPECT_EQ(test::ReadBytes(path_), before_);
}

// A crash after the new chunks and index are on disk, before the header points at them: the
// process dies in the hook, so no destructor runs.
TEST_F(AppendTest, ACrashBeforeTheHeaderWriteLeavesTheOldArchiveReadable) {
  // The default ("fast") death test style forks here, so the child appends to this test's file.
  EXPECT_EXIT(
      {
        ArchiveWriter w = ArchiveWriter::OpenForAppend(path_);
        AppendView(w);
        w.SetBeforeHeaderHookForTest([] { std::_Exit(42); });
        w.Finish();
      },
      ::testing::ExitedWithCode(42), "");
  const std::vector<std::byte> after = test::ReadBytes(path_);
  ASSERT_GT(after.size(), before_.size());  // the appended chunks and index are there ...
  EXPECT_TRUE(std::equal(before_.begin(), before_.end(), after.begin()));  // ... after the old archive
  const ArchiveReader r = ArchiveReader::Open(path_);                      // which is what a reader sees
  EXPECT_EQ(r.file_bytes(), before_.size());
  EXPECT_EQ(r.chunk_count(), 5u);
  EXPECT_FALSE(r.Find(ChunkKind::kView, 1));
  EXPECT_EQ(ManifestViews(ReadManifest(r)).size(), 1u);
  // The next append drops the interrupted one's bytes and commits its own.
  {
    ArchiveWriter w = ArchiveWriter::OpenForAppend(path_);
    AppendView(w);
    w.Finish();
  }
  const ArchiveReader again = ArchiveReader::Open(path_);
  EXPECT_EQ(again.file_bytes(), std::filesystem::file_size(path_));
  EXPECT_EQ(ManifestViews(ReadManifest(again)).size(), 2u);
}

TEST_F(AppendTest, ASecondAppenderIsRefusedWhileTheFirstHoldsTheArchive) {
  ArchiveWriter first = ArchiveWriter::OpenForAppend(path_);
  ExpectError([&] { ArchiveWriter::OpenForAppend(path_); }, ExitCode::kWriteFailure,
              {"another process is adding to this archive"});
  // Readers are not blocked by an append in progress.
  first.AddChunk(ChunkKind::kView, 1, Bytes("x"), 1);
  EXPECT_EQ(ArchiveReader::Open(path_).chunk_count(), 5u);
  first.Finish();
  EXPECT_NO_THROW(ArchiveWriter::OpenForAppend(path_));  // released with the first writer's file
}

TEST_F(AppendTest, AnArchiveReplacedDuringTheAppendIsNotCommittedTo) {
  ArchiveWriter w = ArchiveWriter::OpenForAppend(path_);
  AppendView(w);
  std::filesystem::rename(path_, dir_ / "moved.ooc");
  test::WriteSmallArchive(path_);  // what `ooc-prep build -o` of the same path does
  ExpectError([&] { w.Finish(); }, ExitCode::kWriteFailure, {"was replaced by another file"});
  EXPECT_EQ(test::ReadBytes(path_), before_);
  EXPECT_EQ(ArchiveReader::Open(dir_ / "moved.ooc").chunk_count(), 5u);
}

TEST_F(AppendTest, ArchivesThatCannotBeAppendedToAreRefused) {
  ExpectError([&] { ArchiveWriter::OpenForAppend(dir_ / "missing.ooc"); }, ExitCode::kBadInput,
              {"missing.ooc"});
  // A newer minor version reads, but this build would write its header as its own version.
  std::vector<std::byte> newer = before_;
  ArchiveHeader h = DecodeArchiveHeader(newer, newer.size(), "a.ooc");
  h.version_minor = 9;
  const std::vector<std::byte> head = EncodeArchiveHeader(h);
  std::memcpy(newer.data(), head.data(), head.size());
  std::ofstream(dir_ / "newer.ooc", std::ios::binary)
      .write(reinterpret_cast<const char*>(newer.data()), std::streamsize(newer.size()));
  EXPECT_NO_THROW(ArchiveReader::Open(dir_ / "newer.ooc"));
  ExpectError([&] { ArchiveWriter::OpenForAppend(dir_ / "newer.ooc"); }, ExitCode::kUnsupported,
              {"archive format 1.9 is newer than this build's"});
  ExpectError([&] { ArchiveWriter::OpenForAppend(dir_.path()); }, ExitCode::kBadInput,
              {"not a regular file"});
}

}  // namespace
}  // namespace ooc
