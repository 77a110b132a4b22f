// `ooc-shade serve`, the HTTP/JSON rendering daemon, and the client side of `submit`, `status`, `fetch`.
//
//   POST   /v1/jobs              job (schemas/job.json)      -> 202 {"id"}
//   GET    /v1/jobs/{id}                                     -> schemas/job_status.json
//   GET    /v1/jobs/{id}/image                               -> the EXR (image/x-exr)
//   GET    /v1/jobs/{id}/stats                               -> schemas/stats.json
//   DELETE /v1/jobs/{id}         cancel a queued or running job; delete a finished one
//   GET    /healthz                                          -> {"status": "ok", ...}
// Every error is schemas/error.json with a 4xx/5xx. docs/serve.md has the whole contract.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "ooc/shade/service/http_server.h"
#include "ooc/shade/service/job_queue.h"

namespace ooc::shade {

enum class OnTerm { kFinish, kCancel };  // --on-term: what SIGTERM does to the running job

struct ServeOptions {
  std::filesystem::path root;             // --root: the only folder archives come from
  std::string listen = "127.0.0.1:8080";  // --listen HOST:PORT (PORT 0 = any free port)
  std::filesystem::path token_file;       // --token-file: Bearer token (required off loopback)
  std::size_t max_queue = 16;             // --max-queue: waiting jobs before 429
  std::chrono::seconds result_ttl{3600};  // --result-ttl
  OnTerm on_term = OnTerm::kFinish;       // --on-term finish|cancel
  HttpLimits limits;                      // --max-body-bytes, --max-header-bytes, --max-connections, ...
  std::filesystem::path port_file;        // --port-file: write the bound port here
  std::string device;                     // --device for every render
  JobRunner runner;                       // tests: replaces Render (default: Render)
};

// The daemon: an HTTP server on its own threads plus the job queue.
class Server {
 public:
  // Checks the options, reads the token, makes the private work folder and binds the socket.
  // Throws ooc::Error kBadArguments for a bad --listen, a non-loopback address without
  // --token-file, a missing --root or an empty token; kWriteFailure when it cannot bind.
  explicit Server(ServeOptions options);
  // Shuts down (cancelling a running job), stops HTTP and removes the work folder.
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Starts answering requests on a background thread.
  void Start();
  // Stops taking jobs (POST answers 503), cancels the queued ones, finishes or cancels the
  // running one as `how` says while GETs keep answering, then stops HTTP. Idempotent.
  void Shutdown(OnTerm how);

  int port() const { return port_; }
  const std::string& host() const { return host_; }
  JobQueue& queue() { return *queue_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string host_;
  int port_ = 0;
  std::unique_ptr<JobQueue> queue_;
};

// `ooc-shade serve`: runs a Server until SIGTERM or SIGINT, then shuts it down as
// options.on_term says and returns 0. Throws what Server's constructor throws.
int RunServe(const ServeOptions& options);

// --- Pieces of the server, exposed for tests -------------------------------------------------

// Where an archive named by a job lives, or why it is refused.
struct ArchivePath {
  std::filesystem::path path;  // canonical, under the root (when status == 0)
  int status = 0;              // 0 ok, else the HTTP status: 400, 403 or 404
  std::string code;            // schemas/error.json code
  std::string message;         // names the path as the client gave it, never the root
};
// Resolves `relative` under `root_canonical` (fs::canonical of --root): absolute paths and
// '..' components are 400, anything that resolves outside the root (symlinks included) is
// 403, a missing file is 404. Safe on untrusted input.
ArchivePath ResolveArchive(const std::filesystem::path& root_canonical, std::string_view relative);

// True for 127.0.0.0/8, ::1 and "localhost".
bool IsLoopbackHost(std::string_view host);

// Compares in time that depends only on the lengths, not on where the strings differ.
bool ConstantTimeEquals(std::string_view a, std::string_view b);

// Removes host paths from an error message: `root/` and the work folder disappear, any other
// absolute path becomes "<path>".
std::string ScrubPaths(std::string message, const std::filesystem::path& root,
                       const std::filesystem::path& work);

// The HTTP status for a failed job's error code (bad_input 422, resource_limit 507, ...).
int StatusForJobError(std::string_view code);

// --- Client (`ooc-shade submit | status | fetch`) ---------------------------------------------

struct ClientOptions {
  std::string server = "http://127.0.0.1:8080";  // --server URL
  std::filesystem::path token_file;              // --token-file
};

// POST /v1/jobs; returns the server's answer ({"id"}). Throws ooc::Error: the server's
// error message with a class by HTTP status (4xx bad arguments, 422 bad input, 5xx ...), or
// kBadInput when the server cannot be reached.
nlohmann::json SubmitJob(const ClientOptions& client, const nlohmann::json& job);
// GET /v1/jobs/{id}. Throws like SubmitJob.
nlohmann::json GetJobStatus(const ClientOptions& client, const std::string& id);
// Polls GET /v1/jobs/{id} every `interval` until the job is done, failed or cancelled.
nlohmann::json WaitForJob(const ClientOptions& client, const std::string& id,
                          std::chrono::milliseconds interval = std::chrono::milliseconds(200));
// GET /v1/jobs/{id}/image into `out` (written to a temporary name, then renamed); and
// /stats into `stats` when not empty. Throws ooc::Error (kWriteFailure for the local files).
void FetchJob(const ClientOptions& client, const std::string& id, const std::filesystem::path& out,
              const std::filesystem::path& stats);

}  // namespace ooc::shade
