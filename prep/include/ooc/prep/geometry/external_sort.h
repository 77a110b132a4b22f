// An external merge sort under a host-memory budget: the OUTOFCORESORT* step of
// Algorithm 1 of the paper (lines 2 and 11) for inputs larger than --host-budget, which spill
// sorted runs to disk and merge them, so peak RSS stays near the budget whatever the input.
//
// Records are buffered until the buffer holds the budget, sorted (stably by key) and spilled
// as a run to a temporary file; Finish() merges the runs with a k-way merge whose read
// buffers together stay within the budget (an intermediate merge pass first when there are
// too many runs for useful buffers). When everything fits, Finish() sorts in memory and
// writes no file. Temporary files are removed when the sorter is destroyed, also when a
// write fails or the sink throws.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <queue>
#include <string>
#include <system_error>
#include <thread>
#include <type_traits>
#include <vector>

#include "ooc/format/error.h"

namespace ooc::prep {

template <class Record>
class ExternalSorter {
  static_assert(std::is_trivially_copyable_v<Record>, "records are written to disk as bytes");
  static_assert(std::is_trivially_default_constructible_v<Record>);

 public:
  // Below this budget the merge could not give each run a useful buffer.
  static constexpr std::uint64_t kMinBudgetBytes = 64u << 10;
  // Smallest per-run read buffer of a merge pass; fewer runs are merged at once otherwise.
  static constexpr std::uint64_t kMinReadBufferBytes = 32u << 10;

  // A buffered record: the key, the insertion number that makes the sort stable, the record.
  struct Entry {
    std::uint64_t key;
    std::uint64_t seq;
    Record record;
  };

  // host_budget_bytes bounds the memory the sorter holds (buffer or merge read buffers);
  // throws Error(kResourceLimit) below kMinBudgetBytes. Runs go to files in temp_dir, which
  // must exist; they are named ooc-sort-<pid>-<instance>-<run>.run.
  ExternalSorter(std::uint64_t host_budget_bytes, std::filesystem::path temp_dir)
      : budget_(host_budget_bytes), temp_dir_(std::move(temp_dir)), instance_(NextInstance()) {
    if (budget_ < kMinBudgetBytes)
      ThrowResourceLimit("external sort: host budget of " + std::to_string(budget_) +
                         " bytes is below the minimum of " + std::to_string(kMinBudgetBytes) +
                         " (raise --host-budget)");
    capacity_ = std::max<std::uint64_t>(1, budget_ / sizeof(Entry));
  }
  ~ExternalSorter() { RemoveAllRuns(); }
  ExternalSorter(const ExternalSorter&) = delete;
  ExternalSorter& operator=(const ExternalSorter&) = delete;

  // Optional, before the first Add: announces how many records will come, so the buffer
  // reserves no more address space than they need (by default the first Add reserves the
  // whole budget's worth).
  void Reserve(std::uint64_t expected_records) {
    OOC_CHECK(!finished_);
    if (buffer_.capacity() == 0)
      buffer_.reserve(std::size_t(std::max<std::uint64_t>(1, std::min(expected_records, capacity_))));
  }

  // Adds one record; spills a sorted run when the buffer is full. Throws Error(kWriteFailure)
  // naming the temporary file when it cannot be written. Not after Finish().
  void Add(std::uint64_t key, const Record& record) {
    OOC_CHECK(!finished_);
    // The whole budget at once (untouched pages cost nothing), not by doubling, which would
    // briefly hold 1.5 budgets; only a too-small Reserve() hint leads to one regrowth here.
    if (buffer_.size() == buffer_.capacity()) buffer_.reserve(capacity_);
    buffer_.push_back(Entry{key, count_++, record});
    if (buffer_.size() >= capacity_) SpillRun();
  }

  // Calls sink once per record in ascending key order, records of equal key in the order
  // they were added. Throws Error(kWriteFailure) on a temporary-file failure; exceptions of
  // the sink propagate (the files are still removed). Call once.
  void Finish(const std::function<void(std::uint64_t key, const Record&)>& sink) {
    OOC_CHECK(!finished_);
    finished_ = true;
    if (runs_.empty()) {
      SortBuffer();
      for (const Entry& e : buffer_) sink(e.key, e.record);
      std::vector<Entry>().swap(buffer_);
      return;
    }
    if (!buffer_.empty()) SpillRun();
    std::vector<Entry>().swap(buffer_);  // give the buffer back before the merge buffers
    // Intermediate passes while there are too many runs for kMinReadBufferBytes each: half
    // the budget reads, half writes the merged run.
    const std::uint64_t fan_in = std::max<std::uint64_t>(2, (budget_ / 2) / kMinReadBufferBytes);
    while (runs_.size() > std::max<std::uint64_t>(2, budget_ / kMinReadBufferBytes)) {
      std::vector<Run>& next = next_runs_;  // a member, so a failing pass removes its files
      for (std::size_t first = 0; first < runs_.size(); first += fan_in) {
        const std::size_t last = std::min<std::size_t>(runs_.size(), first + fan_in);
        if (last - first == 1) {
          next.push_back(runs_[first]);
          runs_[first].path.clear();
          continue;
        }
        Run merged{RunPath(run_counter_++), 0};
        next.push_back(merged);  // registered first, so it is removed if the pass fails
        Writer writer(merged.path, std::max<std::uint64_t>(1, (budget_ / 2) / sizeof(Entry)));
        MergeRuns(first, last, budget_ / 2, [&](const Entry& e) {
          writer.Put(e);
          ++next.back().entries;
        });
        writer.Close();
        for (std::size_t r = first; r < last; ++r) RemoveRun(runs_[r]);
      }
      runs_.swap(next);
      next.clear();
    }
    MergeRuns(0, runs_.size(), budget_, [&](const Entry& e) { sink(e.key, e.record); });
    RemoveAllRuns();
  }

  // Runs spilled to disk so far (0 when everything fits in the budget).
  std::uint64_t runs() const { return spilled_runs_; }
  // Records added so far.
  std::uint64_t size() const { return count_; }

 private:
  struct Run {
    std::filesystem::path path;
    std::uint64_t entries = 0;
  };
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  using File = std::unique_ptr<std::FILE, FileCloser>;

  static std::uint64_t NextInstance() {
    static std::atomic<std::uint64_t> counter{0};
    return counter.fetch_add(1);
  }
  static bool Less(const Entry& a, const Entry& b) {
    return a.key < b.key || (a.key == b.key && a.seq < b.seq);
  }
  static std::string Reason() { return std::strerror(errno); }

  std::filesystem::path RunPath(std::uint64_t run) const {
    return temp_dir_ / ("ooc-sort-" + std::to_string(::getpid()) + "-" + std::to_string(instance_) + "-" +
                        std::to_string(run) + ".run");
  }

  // Buffered writer of entries to one run file.
  class Writer {
   public:
    Writer(const std::filesystem::path& path, std::uint64_t buffer_entries)
        : path_(path), file_(std::fopen(path.c_str(), "wb")) {
      if (!file_)
        ThrowWriteFailure("external sort: cannot create temporary file " + path_.string() + ": " + Reason());
      std::setvbuf(file_.get(), nullptr, _IONBF, 0);
      buffer_.reserve(buffer_entries);
    }
    void Put(const Entry& e) {
      buffer_.push_back(e);
      if (buffer_.size() == buffer_.capacity()) Flush();
    }
    void Write(const Entry* data, std::size_t n) {
      if (n && std::fwrite(data, sizeof(Entry), n, file_.get()) != n)
        ThrowWriteFailure("external sort: cannot write temporary file " + path_.string() + ": " + Reason());
    }
    void Close() {
      Flush();
      std::FILE* f = file_.release();
      if (std::fclose(f) != 0)
        ThrowWriteFailure("external sort: cannot write temporary file " + path_.string() + ": " + Reason());
    }

   private:
    void Flush() {
      Write(buffer_.data(), buffer_.size());
      buffer_.clear();
    }
    std::filesystem::path path_;
    File file_;
    std::vector<Entry> buffer_;
  };

  // Sequential reader of one run with its own read buffer.
  class Reader {
   public:
    Reader(const Run& run, std::uint64_t buffer_entries)
        : path_(run.path),
          file_(std::fopen(run.path.c_str(), "rb")),
          remaining_(run.entries),
          capacity_(std::max<std::uint64_t>(1, std::min(buffer_entries, run.entries))),
          buffer_(new Entry[capacity_]) {
      if (!file_)
        ThrowWriteFailure("external sort: cannot reopen temporary file " + path_.string() + ": " + Reason());
      std::setvbuf(file_.get(), nullptr, _IONBF, 0);
    }
    // The current entry, or nullptr at the end of the run.
    const Entry* Peek() {
      if (pos_ == end_ && !Fill()) return nullptr;
      return &buffer_[pos_];
    }
    void Pop() { ++pos_; }

   private:
    bool Fill() {
      if (remaining_ == 0) return false;
      const std::size_t n = std::size_t(std::min(remaining_, capacity_));
      if (std::fread(buffer_.get(), sizeof(Entry), n, file_.get()) != n)
        ThrowWriteFailure("external sort: temporary file " + path_.string() + " was truncated or unreadable");
      remaining_ -= n;
      pos_ = 0;
      end_ = n;
      return true;
    }
    std::filesystem::path path_;
    File file_;
    std::uint64_t remaining_;
    std::uint64_t capacity_;
    std::unique_ptr<Entry[]> buffer_;  // default-initialised: pages are touched when read
    std::size_t pos_ = 0, end_ = 0;
  };

  // k-way merge of runs_[first, last) with read buffers totalling at most read_budget bytes.
  template <class Out>
  void MergeRuns(std::size_t first, std::size_t last, std::uint64_t read_budget, Out&& out) {
    const std::size_t k = last - first;
    const std::uint64_t per_run = std::max<std::uint64_t>(1, read_budget / (k * sizeof(Entry)));
    std::vector<Reader> readers;
    readers.reserve(k);
    for (std::size_t r = first; r < last; ++r) readers.emplace_back(runs_[r], per_run);
    struct Head {
      std::uint64_t key, seq;
      std::size_t reader;
    };
    // Greater-than: std::priority_queue keeps the largest on top.
    auto greater = [](const Head& a, const Head& b) {
      return a.key > b.key || (a.key == b.key && a.seq > b.seq);
    };
    std::priority_queue<Head, std::vector<Head>, decltype(greater)> heap(greater);
    for (std::size_t r = 0; r < k; ++r)
      if (const Entry* e = readers[r].Peek()) heap.push(Head{e->key, e->seq, r});
    while (!heap.empty()) {
      const std::size_t r = heap.top().reader;
      heap.pop();
      const Entry* e = readers[r].Peek();
      out(*e);
      readers[r].Pop();
      if (const Entry* next = readers[r].Peek()) heap.push(Head{next->key, next->seq, r});
    }
  }

  // Less is a total order (the key, then the insertion number), so any correct sort gives the
  // same order: on the hardware threads, the range is cut at its median (nth_element) and each
  // half sorted on its own thread, in place (no second buffer beside the budget's).
  void SortBuffer() {
    const unsigned threads = std::max(1u, std::min(std::thread::hardware_concurrency(), 8u));
    ParallelSort(buffer_.begin(), buffer_.end(), threads);
  }
  using Iterator = typename std::vector<Entry>::iterator;
  static void ParallelSort(Iterator first, Iterator last, unsigned threads) {
    constexpr std::ptrdiff_t kMinParallel = 1 << 16;
    if (threads < 2 || last - first < kMinParallel) {
      std::sort(first, last, Less);
      return;
    }
    const Iterator mid = first + (last - first) / 2;
    std::nth_element(first, mid, last, Less);
    std::thread left([=] { ParallelSort(first, mid, threads / 2); });
    ParallelSort(mid, last, threads - threads / 2);
    left.join();
  }

  void SpillRun() {
    SortBuffer();
    runs_.push_back(Run{RunPath(run_counter_++), buffer_.size()});  // removed even if writing fails
    Writer writer(runs_.back().path, 0);
    writer.Write(buffer_.data(), buffer_.size());
    writer.Close();
    ++spilled_runs_;
    buffer_.clear();
  }

  void RemoveRun(Run& run) {
    if (run.path.empty()) return;
    std::error_code ec;
    std::filesystem::remove(run.path, ec);
    run.path.clear();
  }
  void RemoveAllRuns() {
    for (Run& run : runs_) RemoveRun(run);
    for (Run& run : next_runs_) RemoveRun(run);
    runs_.clear();
    next_runs_.clear();
  }

  std::uint64_t budget_;
  std::filesystem::path temp_dir_;
  std::uint64_t instance_;
  std::uint64_t capacity_ = 0;  // entries the buffer holds before it spills
  std::vector<Entry> buffer_;
  std::vector<Run> runs_;
  std::vector<Run> next_runs_;  // outputs of the intermediate merge pass in progress
  std::uint64_t count_ = 0;
  std::uint64_t run_counter_ = 0;
  std::uint64_t spilled_runs_ = 0;
  bool finished_ = false;
};

}  // namespace ooc::prep
