// The job queue behind `ooc-shade serve`: one render at a time, a bounded queue of the others.
//
// One worker thread renders; waiting jobs queue up to a bound and can be cancelled; results stay
// in a private folder until deleted or a TTL passes. Knows nothing of HTTP (serve.cpp speaks
// it), so it is tested with a fake runner.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "ooc/shade/render/render_options.h"

namespace ooc::shade {

enum class JobState { kQueued, kRunning, kDone, kFailed, kCancelled };
const char* JobStateName(JobState s);  // "queued", "running", "done", "failed", "cancelled"
bool IsFinished(JobState s);           // done, failed or cancelled

// A job's failure, as the API reports it (schemas/error.json's code + message).
struct JobError {
  std::string code;     // "bad_input", "unsupported", "write_failure", "resource_limit", ...
  std::string message;  // already scrubbed of host paths by the runner
};

// A consistent copy of one job's state.
struct JobSnapshot {
  std::string id;
  std::string archive;  // as the client named it (relative to --root)
  std::string view;
  JobState state = JobState::kQueued;
  double progress = 0;  // 0..1
  std::optional<JobError> error;
  std::uint32_t queue_position = 0;  // jobs ahead of it while queued
  double elapsed_s = 0;              // since the render started (0 while queued)
  std::filesystem::path image;       // the EXR, once done
  std::filesystem::path stats_file;  // the stats JSON, once done
  nlohmann::json stats;              // the stats record, once done
};

// Runs one job: renders `options` (output and stats paths point into the job's folder; the
// progress and cancelled hooks are set) and returns the stats record. Throws RenderCancelled
// on cancel and ooc::Error (or anything else) on failure; the queue catches everything.
using JobRunner = std::function<nlohmann::json(const RenderOptions&)>;

// Turns a failure thrown by the runner into what the API reports (no host paths, no internals).
using ErrorMapper = std::function<JobError(std::exception_ptr)>;

struct JobQueueOptions {
  std::size_t max_queue = 16;             // waiting jobs beyond the running one
  std::chrono::seconds result_ttl{3600};  // finished jobs live this long, then vanish
  std::filesystem::path work_dir;         // private folder for outputs (must exist)
  JobRunner runner;                       // required
  ErrorMapper map_error;                  // optional; default: code by ooc::Error class
};

class JobQueue {
 public:
  // Starts the worker thread. Precondition: options.runner is set and work_dir exists.
  explicit JobQueue(JobQueueOptions options);
  // Cancels everything, joins the worker and removes every job folder.
  ~JobQueue();
  JobQueue(const JobQueue&) = delete;
  JobQueue& operator=(const JobQueue&) = delete;

  enum class SubmitResult { kAccepted, kQueueFull, kShuttingDown };
  // Queues a job for `options` (archive already checked by the caller; output/stats are set
  // here). On kAccepted, *id is the new job's id (32 hex digits, unguessable).
  SubmitResult Submit(RenderOptions options, const std::string& archive_label, std::string* id);

  std::optional<JobSnapshot> Get(const std::string& id) const;

  enum class CancelResult { kNotFound, kCancelled, kDeleted };
  // A queued job is cancelled at once; a running one is flagged and stops after its current
  // vertex (state cancelled once it has unwound); a finished job is deleted with its files.
  CancelResult Cancel(const std::string& id);

  // Stops accepting jobs and cancels the queued ones. With cancel_running, flags the running
  // job too. Returns without waiting; WaitIdle waits for the worker to finish.
  void Shutdown(bool cancel_running);
  // Blocks until no job is running or queued.
  void WaitIdle();

  // Drops finished jobs older than the TTL now (the worker also does this every second).
  void ExpireResults();

  // Mean seconds of the recent renders (for Retry-After); 1 when nothing ran yet.
  double MeanRenderSeconds() const;
  std::size_t queued() const;
  bool running() const;

 private:
  struct Job;
  void WorkerLoop();
  void RunJob(const std::shared_ptr<Job>& job);
  void RemoveFiles(const Job& job) const;
  JobSnapshot Snapshot(const Job& job) const;  // mutex_ held

  JobQueueOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;  // the worker: a job arrived, or stop
  std::condition_variable idle_;  // WaitIdle: the worker went idle
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::shared_ptr<Job>> waiting_;
  std::shared_ptr<Job> running_;
  bool accepting_ = true;
  bool stop_ = false;
  double render_seconds_sum_ = 0;
  std::uint32_t render_count_ = 0;
  std::thread worker_;
};

// A fresh random id: 128 bits from std::random_device as 32 lowercase hex digits.
std::string NewJobId();

}  // namespace ooc::shade
