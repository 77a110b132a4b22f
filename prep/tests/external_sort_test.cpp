// Tests of the external merge sort (external_sort.h): order, stability, runs on disk, the
// failure paths and peak memory against the budget.
#include "ooc/prep/geometry/external_sort.h"

#include <gtest/gtest.h>
#include <malloc.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#if defined(__SANITIZE_ADDRESS__)
#define OOC_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define OOC_TEST_ASAN 1
#endif
#endif

namespace ooc::prep {
namespace {

namespace fs = std::filesystem;

// 48 bytes, like layout::Triangle: with the key and sequence number 64 bytes per entry.
struct Record {
  std::uint64_t index;  // insertion order
  std::uint64_t key;    // copy of the key, to check the pairing
  std::uint32_t payload[8];
};
static_assert(sizeof(Record) == 48);

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("ooc-sort-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  std::size_t FileCount() const {
    return std::size_t(std::distance(fs::directory_iterator(path_), fs::directory_iterator()));
  }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

Record MakeRecord(std::uint64_t index, std::uint64_t key) {
  Record r{};
  r.index = index;
  r.key = key;
  for (int k = 0; k < 8; ++k) r.payload[k] = std::uint32_t(index * 2654435761u + std::uint64_t(k));
  return r;
}

// The result of one checked sort.
struct SortOutcome {
  std::uint64_t count = 0;
  std::uint64_t order_errors = 0;      // key decreased
  std::uint64_t stability_errors = 0;  // equal keys out of insertion order
  std::uint64_t payload_errors = 0;    // record does not match its key or index
  std::uint64_t runs = 0;
  std::uint64_t checksum_in = 0, checksum_out = 0;
};

// Sorts n records with keys in [0, key_range) (many duplicates) under `budget` and checks
// order, stability and content while streaming. No allocation proportional to n.
SortOutcome RunSort(std::uint64_t n, std::uint64_t key_range, std::uint64_t budget, const fs::path& dir) {
  SortOutcome out;
  ExternalSorter<Record> sorter(budget, dir);
  std::mt19937_64 rng(42);
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::uint64_t key = rng() % key_range;
    sorter.Add(key, MakeRecord(i, key));
    out.checksum_in += (key + 1) * 0x9E3779B97F4A7C15ull ^ i;
  }
  std::uint64_t last_key = 0, last_index = 0;
  bool first = true;
  sorter.Finish([&](std::uint64_t key, const Record& r) {
    if (!first && key < last_key) ++out.order_errors;
    if (!first && key == last_key && r.index <= last_index) ++out.stability_errors;
    const Record expected = MakeRecord(r.index, key);
    if (r.key != key || std::memcmp(&r, &expected, sizeof(Record)) != 0) ++out.payload_errors;
    out.checksum_out += (key + 1) * 0x9E3779B97F4A7C15ull ^ r.index;
    last_key = key;
    last_index = r.index;
    first = false;
    ++out.count;
  });
  out.runs = sorter.runs();
  return out;
}

std::uint64_t ReadStatusKiB(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t len = std::strlen(field);
  while (std::getline(in, line))
    if (line.compare(0, len, field) == 0) return std::stoull(line.substr(len + 1));
  return 0;
}

TEST(ExternalSort, InMemoryWhenItFits) {
  TempDir dir;
  const SortOutcome o = RunSort(10000, 100, 4u << 20, dir.path());
  EXPECT_EQ(o.count, 10000u);
  EXPECT_EQ(o.runs, 0u);
  EXPECT_EQ(o.order_errors, 0u);
  EXPECT_EQ(o.stability_errors, 0u);
  EXPECT_EQ(o.payload_errors, 0u);
  EXPECT_EQ(o.checksum_in, o.checksum_out);
  EXPECT_EQ(dir.FileCount(), 0u);
}

TEST(ExternalSort, EmptyInput) {
  TempDir dir;
  ExternalSorter<Record> sorter(1u << 20, dir.path());
  int calls = 0;
  sorter.Finish([&](std::uint64_t, const Record&) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ExternalSort, ManyRunsNeedAnIntermediateMergePass) {
  // 64 KiB budget: 1024 entries per run, at most 2 runs per final merge: 40 runs need passes.
  TempDir dir;
  const SortOutcome o = RunSort(40 * 1024 + 17, 50, 64u << 10, dir.path());
  EXPECT_EQ(o.count, 40u * 1024 + 17);
  EXPECT_EQ(o.runs, 41u);
  EXPECT_EQ(o.order_errors, 0u);
  EXPECT_EQ(o.stability_errors, 0u);
  EXPECT_EQ(o.payload_errors, 0u);
  EXPECT_EQ(o.checksum_in, o.checksum_out);
  EXPECT_EQ(dir.FileCount(), 0u) << "run files must be removed";
}

TEST(ExternalSort, BudgetBelowMinimumIsAResourceLimit) {
  TempDir dir;
  try {
    ExternalSorter<Record> sorter(1000, dir.path());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
  }
}

TEST(ExternalSort, UnwritableTempDirIsAWriteFailureNamingThePath) {
  const fs::path missing = fs::temp_directory_path() / "ooc-no-such-dir-for-sort-test" / "deeper";
  ExternalSorter<Record> sorter(64u << 10, missing);
  try {
    for (std::uint64_t i = 0; i < 5000; ++i) sorter.Add(i, MakeRecord(i, i));
    FAIL() << "expected a write failure";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kWriteFailure);
    EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
  }
}

TEST(ExternalSort, FilesAreRemovedWhenTheSinkThrows) {
  TempDir dir;
  {
    ExternalSorter<Record> sorter(64u << 10, dir.path());
    for (std::uint64_t i = 0; i < 5000; ++i) sorter.Add(5000 - i, MakeRecord(i, 5000 - i));
    EXPECT_GT(dir.FileCount(), 0u);
    EXPECT_THROW(sorter.Finish([](std::uint64_t key, const Record&) {
      if (key == 100) throw std::runtime_error("sink failed");
    }),
                 std::runtime_error);
  }
  EXPECT_EQ(dir.FileCount(), 0u);
}

// The memory bound: 32 MiB of records (8× the 4 MiB budget) sort correctly and
// stably in several runs, and the sort's peak RSS stays near the budget. Measured in a forked
// child, so the test binary's own memory does not count: the child resets its peak RSS
// (/proc/self/clear_refs "5"), notes VmRSS, sorts, and reports VmHWM − baseline.
TEST(ExternalSort, EightTimesTheBudgetKeepsPeakRssNearTheBudget) {
  constexpr std::uint64_t kBudget = 4u << 20;
  constexpr std::uint64_t kInputBytes = 32u << 20;
  constexpr std::uint64_t kRecords = kInputBytes / sizeof(ExternalSorter<Record>::Entry);
  // Slack over the budget: heap bookkeeping, stdio, code pages faulted in for the first time.
  constexpr std::uint64_t kSlackBytes = 2u << 20;
  TempDir dir;
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  struct Report {
    SortOutcome outcome;
    std::uint64_t growth_kib;
    int reset_ok;
  };
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::close(fds[0]);
    Report report{};
    // The sort's buffers get fresh pages from mmap instead of reusing free heap pages that the
    // earlier tests of this process left resident (those would hide the sort's real use and
    // made the lower bound below flaky).
    ::mallopt(M_MMAP_THRESHOLD, 64 << 10);
    {
      std::FILE* f = std::fopen("/proc/self/clear_refs", "w");
      report.reset_ok = f && std::fputs("5", f) >= 0;
      if (f) report.reset_ok = (std::fclose(f) == 0) && report.reset_ok;
    }
    const std::uint64_t baseline = ReadStatusKiB("VmRSS:");
    try {
      report.outcome = RunSort(kRecords, 4096, kBudget, dir.path());
    } catch (...) {
      ::_exit(3);
    }
    const std::uint64_t hwm = ReadStatusKiB("VmHWM:");
    report.growth_kib = hwm > baseline ? hwm - baseline : 0;
    const bool ok = ::write(fds[1], &report, sizeof(report)) == ssize_t(sizeof(report));
    ::_exit(ok ? 0 : 4);
  }
  ::close(fds[1]);
  Report report{};
  const ssize_t got = ::read(fds[0], &report, sizeof(report));
  ::close(fds[0]);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child status " << status;
  ASSERT_EQ(got, ssize_t(sizeof(report)));
  EXPECT_EQ(report.outcome.count, kRecords);
  EXPECT_EQ(report.outcome.order_errors, 0u);
  EXPECT_EQ(report.outcome.stability_errors, 0u);
  EXPECT_EQ(report.outcome.payload_errors, 0u);
  EXPECT_EQ(report.outcome.checksum_in, report.outcome.checksum_out);
  EXPECT_GT(report.outcome.runs, 1u);
  EXPECT_EQ(report.outcome.runs, 8u);
  EXPECT_EQ(dir.FileCount(), 0u);
  if (!report.reset_ok)
    GTEST_SKIP() << "cannot reset the peak RSS (/proc/self/clear_refs); sort checked, RSS not";
#ifdef OOC_TEST_ASAN
  GTEST_SKIP() << "AddressSanitizer's shadow memory and quarantine inflate RSS; sort checked, RSS not";
#endif
  std::printf("[ external sort ] %llu MiB input, %llu MiB budget: peak RSS growth %.2f MiB\n",
              (unsigned long long)(kInputBytes >> 20), (unsigned long long)(kBudget >> 20),
              report.growth_kib / 1024.0);
  EXPECT_LT(report.growth_kib * 1024, kBudget + kSlackBytes);
  // And it did use memory of the budget's order (the measurement is not vacuous).
  EXPECT_GT(report.growth_kib * 1024, kBudget / 2);
}

}  // namespace
}  // namespace ooc::prep
