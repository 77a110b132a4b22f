// The host I/O thread: reads into caller memory while the caller computes; errors name the file
// and offset.
#include "ooc/shade/core/io_thread.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

#include "ooc/format/error.h"

namespace ooc::shade {
namespace {

std::byte Pattern(std::uint64_t i) { return std::byte((i * 2654435761u) >> 13); }

class IoThreadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("ooc_io_thread_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    path_ = dir_ / "blocks.bin";
    std::vector<std::byte> bytes(kFileBytes);
    for (std::uint64_t i = 0; i < kFileBytes; ++i) bytes[i] = Pattern(i);
    std::ofstream(path_, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), kFileBytes);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  static constexpr std::uint64_t kFileBytes = 3 << 20;
  std::filesystem::path dir_, path_;
};

TEST_F(IoThreadTest, ReadsRangesWhileTheCallerComputes) {
  IoThread io;
  const std::uint32_t file = io.OpenFile(path_);
  std::mt19937_64 rng(1);
  struct Range {
    std::uint64_t offset, size;
    std::vector<std::byte> dst;
    std::future<void> done;
  };
  std::vector<Range> ranges(64);
  std::uint64_t expected_bytes = 0;
  for (Range& r : ranges) {
    r.size = 1 + rng() % (256 << 10);
    r.offset = rng() % (kFileBytes - r.size + 1);
    r.dst.assign(r.size, std::byte{0});
    expected_bytes += r.size;
  }
  for (Range& r : ranges) r.done = io.Read(file, r.offset, r.size, r.dst.data());
  // The caller keeps computing while the thread reads.
  volatile std::uint64_t sum = 0;
  for (std::uint64_t i = 0; i < 2000000; ++i) sum = sum + i;
  for (Range& r : ranges) {
    r.done.get();
    for (std::uint64_t i = 0; i < r.size; i += 97) ASSERT_EQ(r.dst[i], Pattern(r.offset + i));
    ASSERT_EQ(r.dst[r.size - 1], Pattern(r.offset + r.size - 1));
  }
  const IoStats stats = io.stats();
  EXPECT_EQ(stats.requests, ranges.size());
  EXPECT_EQ(stats.failures, 0u);
  EXPECT_EQ(stats.bytes_read, expected_bytes);
  EXPECT_GT(stats.busy_seconds, 0.0);
}

TEST_F(IoThreadTest, CallbackRunsOnCompletionAndDrainWaits) {
  IoThread io;
  const std::uint32_t file = io.OpenFile(path_);
  std::vector<std::byte> dst(4096);
  std::atomic<int> ok{0}, failed{0};
  for (int k = 0; k < 8; ++k) {
    io.ReadThen(file, std::uint64_t(k) * 4096, 512, dst.data() + k * 512,
                [&](std::exception_ptr e) { (e ? failed : ok).fetch_add(1); });
  }
  io.Drain();
  EXPECT_EQ(ok.load(), 8);
  EXPECT_EQ(failed.load(), 0);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(dst[k * 512 + 5], Pattern(std::uint64_t(k) * 4096 + 5));
}

TEST_F(IoThreadTest, ShortReadIsAnErrorNamingFileAndOffset) {
  IoThread io;
  const std::uint32_t file = io.OpenFile(path_);
  std::vector<std::byte> dst(8192);
  const std::uint64_t offset = kFileBytes - 100;
  auto future = io.Read(file, offset, dst.size(), dst.data());
  try {
    future.get();
    FAIL() << "a read past the end must fail";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    const std::string message = e.what();
    EXPECT_NE(message.find(path_.string()), std::string::npos) << message;
    EXPECT_NE(message.find(std::to_string(offset)), std::string::npos) << message;
    EXPECT_NE(message.find("short read"), std::string::npos) << message;
  }
  // The 100 bytes that exist were still read; and the thread goes on serving.
  EXPECT_EQ(dst[99], Pattern(kFileBytes - 1));
  auto again = io.Read(file, 0, 16, dst.data());
  EXPECT_NO_THROW(again.get());
  EXPECT_EQ(io.stats().failures, 1u);
  // A far offset (beyond off_t) is a short read as well, never a crash.
  EXPECT_THROW(io.Read(file, UINT64_MAX - 4, 8, dst.data()).get(), Error);
}

TEST_F(IoThreadTest, ReadErrorAndMissingFile) {
  IoThread io;
  // Reading a directory fails with EISDIR: the error path of pread.
  const std::uint32_t dir = io.OpenFile(dir_);
  std::vector<std::byte> dst(16);
  try {
    io.Read(dir, 4096, 16, dst.data()).get();
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("byte offset 4096"), std::string::npos) << e.what();
  }
  try {
    io.OpenFile(dir_ / "missing.bin");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("missing.bin"), std::string::npos);
  }
}

TEST_F(IoThreadTest, DestructorFinishesQueuedReads) {
  std::vector<std::byte> dst(1 << 20);
  std::future<void> last;
  {
    IoThread io;
    const std::uint32_t file = io.OpenFile(path_);
    for (int k = 0; k < 16; ++k)
      last = io.Read(file, std::uint64_t(k) << 16, 1 << 16, dst.data() + (k << 16));
  }
  ASSERT_EQ(last.wait_for(std::chrono::seconds(0)), std::future_status::ready);
  EXPECT_NO_THROW(last.get());
  EXPECT_EQ(dst[(15 << 16) + 3], Pattern((15u << 16) + 3));
}

}  // namespace
}  // namespace ooc::shade
