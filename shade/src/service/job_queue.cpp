// The job queue of `ooc-shade serve`: a FIFO of waiting jobs, rendered one at a time.
// One worker thread renders them (one device, and the renderer already uses every core).
#include "ooc/shade/service/job_queue.h"

#include <algorithm>
#include <cstdio>
#include <random>

#include "ooc/format/error.h"
#include "ooc/format/log.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const char* CodeName(ExitCode c) {
  switch (c) {
    case ExitCode::kBadArguments:
      return "bad_request";
    case ExitCode::kBadInput:
      return "bad_input";
    case ExitCode::kUnsupported:
      return "unsupported";
    case ExitCode::kWriteFailure:
      return "write_failure";
    case ExitCode::kResourceLimit:
      return "resource_limit";
    case ExitCode::kOk:
      break;
  }
  return "internal";
}

JobError DefaultMapError(std::exception_ptr ep) {
  try {
    std::rethrow_exception(ep);
  } catch (const Error& e) {
    return {CodeName(e.code()), e.what()};
  } catch (const std::bad_alloc&) {
    return {"resource_limit", "out of host memory"};
  } catch (...) {
    return {"internal", "internal error"};
  }
}

}  // namespace

struct JobQueue::Job {
  std::string id, archive, view;
  RenderOptions options;
  fs::path dir;
  JobState state = JobState::kQueued;
  std::atomic<double> progress{0};
  std::atomic<bool> cancel{false};
  std::optional<JobError> error;
  nlohmann::json stats;
  Clock::time_point started{}, finished{};
};

const char* JobStateName(JobState s) {
  switch (s) {
    case JobState::kQueued:
      return "queued";
    case JobState::kRunning:
      return "running";
    case JobState::kDone:
      return "done";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
  }
  return "failed";
}

bool IsFinished(JobState s) {
  return s == JobState::kDone || s == JobState::kFailed || s == JobState::kCancelled;
}

std::string NewJobId() {
  static std::mutex mutex;
  static std::random_device device;
  std::lock_guard lock(mutex);
  std::string id;
  for (int i = 0; i < 4; ++i) {
    char buf[9];
    std::snprintf(buf, sizeof buf, "%08x", unsigned(device()));
    id += buf;
  }
  return id;
}

JobQueue::JobQueue(JobQueueOptions options) : options_(std::move(options)) {
  OOC_CHECK(options_.runner != nullptr);
  if (!options_.map_error) options_.map_error = DefaultMapError;
  worker_ = std::thread([this] { WorkerLoop(); });
}

JobQueue::~JobQueue() {
  Shutdown(true);
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
  for (const auto& [id, job] : jobs_) RemoveFiles(*job);
}

JobQueue::SubmitResult JobQueue::Submit(RenderOptions options, const std::string& archive_label,
                                        std::string* id) {
  std::lock_guard lock(mutex_);
  if (!accepting_) return SubmitResult::kShuttingDown;
  if (waiting_.size() >= options_.max_queue) return SubmitResult::kQueueFull;
  auto job = std::make_shared<Job>();
  do job->id = NewJobId();
  while (jobs_.count(job->id));
  job->archive = archive_label;
  job->view = options.view;
  job->dir = options_.work_dir / job->id;
  std::error_code ec;
  fs::create_directory(job->dir, ec);
  if (ec) ThrowWriteFailure("cannot create a job folder in the daemon's work folder");
  options.output = job->dir / "image.exr";
  options.stats = job->dir / "stats.json";
  options.png.clear();
  job->options = std::move(options);
  jobs_[job->id] = job;
  waiting_.push_back(job);
  *id = job->id;
  wake_.notify_all();
  return SubmitResult::kAccepted;
}

JobSnapshot JobQueue::Snapshot(const Job& job) const {
  JobSnapshot s;
  s.id = job.id;
  s.archive = job.archive;
  s.view = job.view;
  s.state = job.state;
  s.progress = job.state == JobState::kDone ? 1.0 : std::clamp(job.progress.load(), 0.0, 1.0);
  s.error = job.error;
  if (job.state == JobState::kQueued) {
    const auto it =
        std::find_if(waiting_.begin(), waiting_.end(), [&](const auto& j) { return j.get() == &job; });
    s.queue_position = std::uint32_t(it - waiting_.begin()) + (running_ ? 1 : 0);
  } else if (job.started != Clock::time_point{}) {
    const auto end = IsFinished(job.state) ? job.finished : Clock::now();
    s.elapsed_s = std::chrono::duration<double>(end - job.started).count();
  }
  if (job.state == JobState::kDone) {
    s.image = job.options.output;
    s.stats_file = job.options.stats;
    s.stats = job.stats;
  }
  return s;
}

std::optional<JobSnapshot> JobQueue::Get(const std::string& id) const {
  std::lock_guard lock(mutex_);
  const auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  return Snapshot(*it->second);
}

JobQueue::CancelResult JobQueue::Cancel(const std::string& id) {
  std::shared_ptr<Job> removed;
  {
    std::lock_guard lock(mutex_);
    const auto it = jobs_.find(id);
    if (it == jobs_.end()) return CancelResult::kNotFound;
    const std::shared_ptr<Job> job = it->second;
    switch (job->state) {
      case JobState::kQueued:
        waiting_.erase(std::find(waiting_.begin(), waiting_.end(), job));
        job->state = JobState::kCancelled;
        job->finished = Clock::now();
        idle_.notify_all();
        return CancelResult::kCancelled;
      case JobState::kRunning:
        job->cancel = true;  // the render checks it after every vertex
        return CancelResult::kCancelled;
      default:
        removed = job;
        jobs_.erase(it);
    }
  }
  RemoveFiles(*removed);
  return CancelResult::kDeleted;
}

void JobQueue::Shutdown(bool cancel_running) {
  std::lock_guard lock(mutex_);
  accepting_ = false;
  for (const auto& job : waiting_) {
    job->state = JobState::kCancelled;
    job->finished = Clock::now();
  }
  waiting_.clear();
  if (cancel_running && running_) running_->cancel = true;
  idle_.notify_all();
}

void JobQueue::WaitIdle() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return !running_ && waiting_.empty(); });
}

void JobQueue::ExpireResults() {
  std::vector<std::shared_ptr<Job>> expired;
  {
    std::lock_guard lock(mutex_);
    const auto now = Clock::now();
    for (auto it = jobs_.begin(); it != jobs_.end();) {
      const Job& j = *it->second;
      if (IsFinished(j.state) && now - j.finished >= options_.result_ttl) {
        expired.push_back(it->second);
        it = jobs_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (const auto& j : expired) RemoveFiles(*j);
}

double JobQueue::MeanRenderSeconds() const {
  std::lock_guard lock(mutex_);
  return render_count_ ? render_seconds_sum_ / render_count_ : 1.0;
}

std::size_t JobQueue::queued() const {
  std::lock_guard lock(mutex_);
  return waiting_.size();
}

bool JobQueue::running() const {
  std::lock_guard lock(mutex_);
  return running_ != nullptr;
}

void JobQueue::RemoveFiles(const Job& job) const {
  // A download in progress keeps its open file; unlinking does not disturb it.
  std::error_code ec;
  fs::remove_all(job.dir, ec);
}

void JobQueue::WorkerLoop() {
  for (;;) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock lock(mutex_);
      // Wakes at least once a second to expire results.
      wake_.wait_for(lock, std::chrono::seconds(1), [&] { return stop_ || !waiting_.empty(); });
      if (stop_) return;
      if (!waiting_.empty()) {
        job = waiting_.front();
        waiting_.pop_front();
        job->state = JobState::kRunning;
        job->started = Clock::now();
        running_ = job;
      }
    }
    ExpireResults();
    if (!job) continue;
    RunJob(job);
    std::lock_guard lock(mutex_);
    running_.reset();
    render_seconds_sum_ += std::chrono::duration<double>(job->finished - job->started).count();
    ++render_count_;
    idle_.notify_all();
  }
}

void JobQueue::RunJob(const std::shared_ptr<Job>& job) {
  RenderOptions o = job->options;
  Job* j = job.get();
  o.progress = [j](double f) { j->progress = f; };
  o.cancelled = [j] { return j->cancel.load(); };
  JobState state = JobState::kDone;
  std::optional<JobError> error;
  nlohmann::json stats;
  try {
    if (j->cancel) throw RenderCancelled();
    stats = options_.runner(o);
  } catch (const RenderCancelled&) {
    state = JobState::kCancelled;
  } catch (...) {
    state = JobState::kFailed;
    error = options_.map_error(std::current_exception());
  }
  if (state != JobState::kDone) {
    // A failed or cancelled job keeps no partial outputs.
    std::error_code ec;
    fs::remove(o.output, ec);
    fs::remove(o.stats, ec);
  }
  LogInfo("job " + j->id + " (" + j->archive + "): " + JobStateName(state) +
          (error ? ": " + error->message : std::string()));
  std::lock_guard lock(mutex_);
  j->state = state;
  j->error = std::move(error);
  j->stats = std::move(stats);
  j->finished = Clock::now();
}

}  // namespace ooc::shade
