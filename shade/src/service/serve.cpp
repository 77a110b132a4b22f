// `ooc-shade serve`: the HTTP/JSON rendering daemon over cpp-httplib, and its shell client.
// The daemon survives any single bad job or request: everything a job throws is caught at the
// job boundary (job_queue.cpp), everything a handler throws becomes a 500 with a generic body.
#include "ooc/shade/service/serve.h"

#include <httplib.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/version.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/job_options.h"
#include "ooc/shade/service/json_schema.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kJson = "application/json";
constexpr std::size_t kMaxTokenBytes = 4096;
constexpr int kHttpThreads = 16;  // status polls must not wait behind slow clients

std::string ErrorBody(std::string_view code, std::string_view message, const std::string* pointer = nullptr) {
  json e = {{"code", code}, {"message", message}};
  if (pointer) e["pointer"] = *pointer;
  return json{{"error", e}}.dump();
}

void SendError(httplib::Response& res, int status, std::string_view code, std::string_view message) {
  res.status = status;
  res.set_content(ErrorBody(code, message), kJson);
}

bool IsUnder(const fs::path& p, const fs::path& root) {
  auto [r, q] = std::mismatch(root.begin(), root.end(), p.begin(), p.end());
  // A trailing empty component ("root/") of root matches anything.
  return r == root.end() || (std::next(r) == root.end() && r->empty());
}

std::string ReadToken(const fs::path& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) ThrowBadArguments("--token-file " + file.string() + ": cannot read it");
  std::string token(kMaxTokenBytes + 1, '\0');
  f.read(token.data(), std::streamsize(token.size()));
  token.resize(std::size_t(f.gcount()));
  if (token.size() > kMaxTokenBytes)
    ThrowBadArguments("--token-file " + file.string() + ": longer than 4 KiB");
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back()))) token.pop_back();
  while (!token.empty() && std::isspace(static_cast<unsigned char>(token.front())))
    token.erase(token.begin());
  if (token.empty()) ThrowBadArguments("--token-file " + file.string() + ": the token is empty");
  return token;
}

// "HOST:PORT" or "[V6]:PORT".
std::pair<std::string, int> ParseListen(const std::string& listen) {
  std::string host, port;
  if (!listen.empty() && listen.front() == '[') {
    const auto close = listen.find(']');
    if (close == std::string::npos || close + 1 >= listen.size() || listen[close + 1] != ':')
      ThrowBadArguments("--listen " + listen + ": expected HOST:PORT or [IPV6]:PORT");
    host = listen.substr(1, close - 1);
    port = listen.substr(close + 2);
  } else {
    const auto colon = listen.rfind(':');
    if (colon == std::string::npos) ThrowBadArguments("--listen " + listen + ": expected HOST:PORT");
    host = listen.substr(0, colon);
    port = listen.substr(colon + 1);
  }
  if (host.empty() || port.empty() || port.size() > 5 || !std::all_of(port.begin(), port.end(), ::isdigit) ||
      std::stoi(port) > 65535)
    ThrowBadArguments("--listen " + listen + ": expected HOST:PORT with PORT in 0..65535");
  return {host, std::stoi(port)};
}

// The generic text of each failure class; the scrubbed detail follows it.
std::string GenericMessage(const std::string& code) {
  if (code == "bad_input") return "the archive could not be read";
  if (code == "bad_request") return "the job does not fit the archive";
  if (code == "unsupported") return "unsupported";
  if (code == "resource_limit") return "the render needs more than the allowed resources";
  if (code == "write_failure") return "the daemon could not write the job's outputs";
  return "internal error";
}

json StatusJson(const JobSnapshot& s) {
  json j = {{"id", s.id},
            {"state", JobStateName(s.state)},
            {"progress", s.progress},
            {"archive", s.archive},
            {"view", s.view}};
  if (s.state == JobState::kQueued)
    j["queue_position"] = s.queue_position;
  else
    j["elapsed_s"] = s.elapsed_s;
  if (s.error) j["error"] = {{"code", s.error->code}, {"message", s.error->message}};
  return j;
}

// Before Render opens it, the view's graph file (named inside the archive, so hostile) must
// also lie under the root.
void CheckGraphUnderRoot(const RenderOptions& o, const fs::path& root) {
  const ArchiveReader archive = ArchiveReader::Open(o.archive);
  const auto view = FindManifestView(ReadManifest(archive), o.view);
  if (!view || view->graph_file.empty()) return;  // Render reports it
  std::error_code ec;
  const fs::path g = fs::weakly_canonical(o.archive.parent_path() / view->graph_file, ec);
  if (ec || !IsUnder(g, root))
    ThrowBadInput("the archive's graph file for view '" + o.view + "' lies outside the root");
}

}  // namespace

// --- pieces -------------------------------------------------------------------------------------

bool IsLoopbackHost(std::string_view host) {
  if (host == "localhost" || host == "::1") return true;
  if (host.rfind("127.", 0) != 0) return false;
  // 127.a.b.c with numeric parts.
  int dots = 0;
  for (char c : host) {
    if (c == '.')
      ++dots;
    else if (!std::isdigit(static_cast<unsigned char>(c)))
      return false;
  }
  return dots == 3;
}

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  const std::size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

ArchivePath ResolveArchive(const fs::path& root, std::string_view relative) {
  ArchivePath r;
  const std::string shown(relative.substr(0, std::min<std::size_t>(relative.size(), 256)));
  auto refuse = [&](int status, const char* code, const std::string& why) {
    r.status = status;
    r.code = code;
    r.message = "archive '" + shown + "': " + why;
    return r;
  };
  if (relative.empty()) return refuse(400, "bad_path", "empty path");
  if (relative.find('\0') != std::string_view::npos) return refuse(400, "bad_path", "NUL in the path");
  const fs::path p{std::string(relative)};
  if (p.is_absolute() || p.has_root_directory() || p.has_root_name())
    return refuse(400, "bad_path", "absolute paths are refused; name the archive relative to the root");
  for (const auto& part : p)
    if (part == "..") return refuse(400, "bad_path", "'..' is refused");
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(root / p, ec);
  if (ec) return refuse(404, "archive_not_found", "cannot resolve it");
  if (!IsUnder(canonical, root)) return refuse(403, "forbidden_path", "it resolves outside the root");
  if (!fs::is_regular_file(canonical, ec))
    return refuse(404, "archive_not_found", "no such archive under the root");
  r.path = canonical;
  return r;
}

std::string ScrubPaths(std::string m, const fs::path& root, const fs::path& work) {
  auto replace_all = [&](const std::string& from, const std::string& to) {
    if (from.empty()) return;
    for (std::size_t at = m.find(from); at != std::string::npos; at = m.find(from, at + to.size()))
      m.replace(at, from.size(), to);
  };
  replace_all(root.string() + "/", "");
  replace_all(root.string(), ".");
  replace_all(work.string(), "<job>");
  // Any other absolute path: starts a word with '/'.
  std::string out;
  for (std::size_t i = 0; i < m.size();) {
    const bool word_start = i == 0 || std::string_view(" \t'\"(=[,").find(m[i - 1]) != std::string_view::npos;
    if (m[i] == '/' && word_start) {
      std::size_t j = i;
      while (j < m.size() && std::string_view(" \t'\":,)]").find(m[j]) == std::string_view::npos) ++j;
      out += "<path>";
      i = j;
    } else {
      out += m[i++];
    }
  }
  return out;
}

int StatusForJobError(std::string_view code) {
  if (code == "bad_request") return 400;
  if (code == "bad_input") return 422;
  if (code == "unsupported") return 501;
  if (code == "resource_limit") return 507;
  return 500;
}

// --- the server ---------------------------------------------------------------------------------

// cpp-httplib 0.11 listens with a backlog of 5: a burst of clients overflows it and the kernel
// drops their handshakes. The socket is a protected member; re-listening raises the backlog.
struct HttpServer : httplib::Server {
  void RaiseBacklog() { ::listen(svr_sock_, SOMAXCONN); }
};

namespace {

// A private folder (mode 0700) for the jobs' outputs, under $TMPDIR.
fs::path MakeWorkFolder() {
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = (tmp && *tmp ? std::string(tmp) : std::string("/tmp")) + "/ooc-shade-serve-XXXXXX";
  if (!::mkdtemp(templ.data())) ThrowWriteFailure("cannot create the daemon's private folder in " + templ);
  return templ;
}

// Bodies for the errors httplib answers itself (404 no route, 413, 400 bad request line).
void HandleHttpError(const httplib::Request&, httplib::Response& res) {
  if (!res.body.empty()) return;
  if (res.status == 404)
    SendError(res, 404, "not_found", "no such endpoint");
  else if (res.status == 413)
    SendError(res, 413, "payload_too_large", "the request body is too large");
  else if (res.status == 405)
    SendError(res, 405, "method_not_allowed", "method not allowed");
  else if (res.status >= 500)
    SendError(res, res.status, "internal", "internal error");
  else
    SendError(res, res.status, "bad_request", "bad request");
}

// Whatever a handler throws: logged, and a 500 with a generic body.
void HandleException(const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
  try {
    std::rethrow_exception(ep);
  } catch (const std::exception& e) {
    LogWarn(std::string("request failed: ") + e.what());
  } catch (...) {
  }
  SendError(res, 500, "internal", "internal error");
}

void SendInvalidJob(httplib::Response& res, const std::string& pointer, const std::string& message) {
  res.status = 400;
  res.set_content(ErrorBody("invalid_job", message, &pointer), kJson);
}

}  // namespace

struct Server::Impl {
  ServeOptions options;
  fs::path root;              // canonical
  fs::path work;              // private temp folder (0700)
  std::string token;          // empty: no authentication
  JobQueue* queue = nullptr;  // the Server's, once it exists
  HttpServer http;
  std::thread thread;
  std::mutex shutdown_mutex;
  bool shut_down = false;

  JobError MapError(std::exception_ptr ep) const;
  JobRunner DefaultRunner() const;
  void ConfigureHttp();
  void RegisterRoutes();

  // Before routing: answers 401 unless the request carries the token (or needs none).
  httplib::Server::HandlerResponse Authenticate(const httplib::Request& req, httplib::Response& res) const;
  // The routes of serve.h's table.
  void HandleSubmit(const httplib::Request& req, httplib::Response& res);
  void HandleStatus(const httplib::Request& req, httplib::Response& res);
  void HandleImage(const httplib::Request& req, httplib::Response& res);
  void HandleStats(const httplib::Request& req, httplib::Response& res);
  void HandleDelete(const httplib::Request& req, httplib::Response& res);
  void HandleHealth(const httplib::Request& req, httplib::Response& res);

  // The job the path names; answers 404 and returns nullopt when there is none.
  std::optional<JobSnapshot> FindJob(const httplib::Request& req, httplib::Response& res) const;
  // The job the path names when it is done; otherwise answers why there is no result.
  std::optional<JobSnapshot> FinishedJob(const httplib::Request& req, httplib::Response& res) const;
};

JobError Server::Impl::MapError(std::exception_ptr ep) const {
  try {
    std::rethrow_exception(ep);
  } catch (const Error& e) {
    const char* code = "internal";
    switch (e.code()) {
      case ExitCode::kBadArguments:
        code = "bad_request";
        break;
      case ExitCode::kBadInput:
        code = "bad_input";
        break;
      case ExitCode::kUnsupported:
        code = "unsupported";
        break;
      case ExitCode::kWriteFailure:
        code = "write_failure";
        break;
      case ExitCode::kResourceLimit:
        code = "resource_limit";
        break;
      case ExitCode::kOk:
        break;
    }
    std::string message = GenericMessage(code);
    // A write failure's detail is about the daemon's own folder: nothing for the client.
    if (e.code() != ExitCode::kWriteFailure) message += ": " + ScrubPaths(e.what(), root, work);
    return {code, message};
  } catch (const std::bad_alloc&) {
    return {"resource_limit", "the render ran out of host memory"};
  } catch (const std::exception& e) {
    LogWarn(std::string("job failed with an internal error: ") + e.what());
    return {"internal", "internal error"};
  } catch (...) {
    return {"internal", "internal error"};
  }
}

// Render on --device, once the view's graph file is known to lie under the root.
JobRunner Server::Impl::DefaultRunner() const {
  return [root = root, device = options.device](const RenderOptions& ro) {
    RenderOptions r = ro;
    r.device = device;
    CheckGraphUnderRoot(r, root);
    return Render(r);
  };
}

void Server::Impl::ConfigureHttp() {
  http.new_task_queue = [] { return new httplib::ThreadPool(kHttpThreads); };
  http.set_payload_max_length(options.max_body_bytes);
  http.set_keep_alive_timeout(5);
  http.set_read_timeout(5, 0);
  http.set_write_timeout(10, 0);
}

void Server::Impl::RegisterRoutes() {
  using Handler = void (Impl::*)(const httplib::Request&, httplib::Response&);
  auto route = [this](Handler handler) {
    return
        [this, handler](const httplib::Request& req, httplib::Response& res) { (this->*handler)(req, res); };
  };
  // Authentication before routing, so an unauthenticated body is never read.
  http.set_pre_routing_handler(
      [this](const httplib::Request& req, httplib::Response& res) { return Authenticate(req, res); });
  http.set_error_handler(HandleHttpError);
  http.set_exception_handler(HandleException);
  http.Get("/healthz", route(&Impl::HandleHealth));
  http.Post("/v1/jobs", route(&Impl::HandleSubmit));
  http.Get(R"(/v1/jobs/([^/]+))", route(&Impl::HandleStatus));
  http.Get(R"(/v1/jobs/([^/]+)/stats)", route(&Impl::HandleStats));
  http.Get(R"(/v1/jobs/([^/]+)/image)", route(&Impl::HandleImage));
  http.Delete(R"(/v1/jobs/([^/]+))", route(&Impl::HandleDelete));
}

httplib::Server::HandlerResponse Server::Impl::Authenticate(const httplib::Request& req,
                                                            httplib::Response& res) const {
  if (token.empty() || req.path == "/healthz") return httplib::Server::HandlerResponse::Unhandled;
  const std::string auth = req.get_header_value("Authorization");
  const std::string_view prefix = "Bearer ";
  if (auth.size() > prefix.size() && auth.compare(0, prefix.size(), prefix) == 0 &&
      ConstantTimeEquals(std::string_view(auth).substr(prefix.size()), token))
    return httplib::Server::HandlerResponse::Unhandled;
  res.set_header("WWW-Authenticate", "Bearer realm=\"ooc-shade\"");
  SendError(res, 401, "unauthorized", "a valid 'Authorization: Bearer TOKEN' header is required");
  return httplib::Server::HandlerResponse::Handled;
}

void Server::Impl::HandleSubmit(const httplib::Request& req, httplib::Response& res) {
  const json job = json::parse(req.body, nullptr, false);
  if (job.is_discarded()) return SendError(res, 400, "bad_json", "the body is not valid JSON");
  if (auto v = JsonSchema::Builtin("job").Validate(job)) {
    const std::string where = v->pointer.empty() ? "the job" : v->pointer;
    return SendInvalidJob(res, v->pointer, where + " " + v->message);
  }
  const std::string archive = job["archive"].get<std::string>();
  const ArchivePath a = ResolveArchive(root, archive);
  if (a.status) return SendError(res, a.status, a.code, a.message);
  RenderOptions o;
  o.archive = a.path;
  if (auto wrong = ReadJobFields(job, o)) return SendInvalidJob(res, wrong->pointer, wrong->message);
  std::string id;
  switch (queue->Submit(std::move(o), archive, &id)) {
    case JobQueue::SubmitResult::kAccepted:
      res.status = 202;
      res.set_header("Location", "/v1/jobs/" + id);
      res.set_content(json{{"id", id}}.dump(), kJson);
      return;
    case JobQueue::SubmitResult::kQueueFull: {
      const double wait = std::ceil(queue->MeanRenderSeconds());
      res.set_header("Retry-After", std::to_string(std::max(1, int(std::min(wait, 3600.0)))));
      return SendError(res, 429, "queue_full", "the job queue is full; retry later");
    }
    case JobQueue::SubmitResult::kShuttingDown:
      return SendError(res, 503, "shutting_down", "the daemon is shutting down");
  }
}

std::optional<JobSnapshot> Server::Impl::FindJob(const httplib::Request& req, httplib::Response& res) const {
  auto snap = queue->Get(req.matches[1].str());
  if (!snap) SendError(res, 404, "not_found", "no such job");
  return snap;
}

std::optional<JobSnapshot> Server::Impl::FinishedJob(const httplib::Request& req,
                                                     httplib::Response& res) const {
  auto snap = FindJob(req, res);
  if (!snap) return snap;
  if (snap->state == JobState::kDone) return snap;
  if (snap->state == JobState::kFailed && snap->error)
    SendError(res, StatusForJobError(snap->error->code), snap->error->code, snap->error->message);
  else if (snap->state == JobState::kCancelled)
    SendError(res, 409, "cancelled", "the job was cancelled");
  else
    SendError(res, 409, "not_ready", std::string("the job is ") + JobStateName(snap->state));
  return std::nullopt;
}

void Server::Impl::HandleStatus(const httplib::Request& req, httplib::Response& res) {
  if (auto snap = FindJob(req, res)) res.set_content(StatusJson(*snap).dump(), kJson);
}

void Server::Impl::HandleStats(const httplib::Request& req, httplib::Response& res) {
  if (auto snap = FinishedJob(req, res)) res.set_content(snap->stats.dump(2), kJson);
}

void Server::Impl::HandleImage(const httplib::Request& req, httplib::Response& res) {
  auto snap = FinishedJob(req, res);
  if (!snap) return;
  // The open stream keeps the file readable even if the job is deleted or expires meanwhile.
  auto file = std::make_shared<std::ifstream>(snap->image, std::ios::binary);
  std::error_code size_error;
  const auto size = fs::file_size(snap->image, size_error);
  if (!*file || size_error) return SendError(res, 404, "not_found", "the job's image is gone");
  res.set_header("Content-Disposition", "attachment; filename=\"" + snap->id + ".exr\"");
  res.set_content_provider(std::size_t(size), "image/x-exr",
                           [file](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
                             char buf[64 * 1024];
                             file->clear();
                             file->seekg(std::streamoff(offset));
                             file->read(buf, std::streamsize(std::min(length, sizeof buf)));
                             const std::streamsize n = file->gcount();
                             if (n <= 0) return false;
                             // false when the client hung up: httplib drops the connection.
                             return sink.write(buf, std::size_t(n));
                           });
}

void Server::Impl::HandleDelete(const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1].str();
  switch (queue->Cancel(id)) {
    case JobQueue::CancelResult::kNotFound:
      return SendError(res, 404, "not_found", "no such job");
    case JobQueue::CancelResult::kDeleted:
      res.status = 204;
      return;
    case JobQueue::CancelResult::kCancelled:
      if (auto snap = queue->Get(id)) res.set_content(StatusJson(*snap).dump(), kJson);
      return;
  }
}

void Server::Impl::HandleHealth(const httplib::Request&, httplib::Response& res) {
  const json h = {{"status", "ok"},
                  {"version", OOC_VERSION_STRING},
                  {"queued", queue->queued()},
                  {"running", queue->running()}};
  res.set_content(h.dump(), kJson);
}

Server::Server(ServeOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.options = std::move(options);
  const ServeOptions& opts = s.options;
  std::error_code ec;
  if (opts.root.empty()) ThrowBadArguments("--root is required");
  s.root = fs::canonical(opts.root, ec);
  if (ec || !fs::is_directory(s.root)) ThrowBadArguments("--root " + opts.root.string() + ": not a folder");
  auto [host, port] = ParseListen(opts.listen);
  if (!opts.token_file.empty()) s.token = ReadToken(opts.token_file);
  if (!IsLoopbackHost(host) && s.token.empty())
    ThrowBadArguments("--listen " + opts.listen + " is beyond loopback: --token-file is required");
  if (opts.max_queue == 0) ThrowBadArguments("--max-queue must be at least 1");

  // A client that hangs up mid-download must not kill the daemon with SIGPIPE.
  ::signal(SIGPIPE, SIG_IGN);
  s.work = MakeWorkFolder();

  JobQueueOptions q;
  q.max_queue = opts.max_queue;
  q.result_ttl = opts.result_ttl;
  q.work_dir = s.work;
  q.runner = opts.runner ? opts.runner : s.DefaultRunner();
  q.map_error = [&s](std::exception_ptr ep) { return s.MapError(ep); };
  queue_ = std::make_unique<JobQueue>(std::move(q));
  s.queue = queue_.get();
  s.ConfigureHttp();
  s.RegisterRoutes();

  host_ = host;
  if (port == 0) {
    port_ = s.http.bind_to_any_port(host);
    if (port_ < 0) port_ = 0;
  } else {
    port_ = s.http.bind_to_port(host, port) ? port : 0;
  }
  if (port_ > 0) s.http.RaiseBacklog();
  if (port_ <= 0) {
    queue_.reset();
    fs::remove_all(s.work, ec);
    ThrowWriteFailure("--listen " + opts.listen + ": cannot bind (in use, or not an address of this host)");
  }
}

void Server::Start() {
  impl_->thread = std::thread([this] { impl_->http.listen_after_bind(); });
  if (!impl_->options.port_file.empty()) {
    const fs::path tmp = impl_->options.port_file.string() + ".tmp";
    {
      std::ofstream f(tmp);
      f << port_ << "\n";
      if (!f) ThrowWriteFailure("--port-file " + impl_->options.port_file.string() + ": cannot write it");
    }
    fs::rename(tmp, impl_->options.port_file);
  }
}

void Server::Shutdown(OnTerm how) {
  std::lock_guard lock(impl_->shutdown_mutex);
  if (impl_->shut_down) return;
  impl_->shut_down = true;
  queue_->Shutdown(how == OnTerm::kCancel);
  queue_->WaitIdle();
  impl_->http.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

Server::~Server() {
  Shutdown(OnTerm::kCancel);
  queue_.reset();  // removes the job folders
  std::error_code ec;
  fs::remove_all(impl_->work, ec);
}

int RunServe(const ServeOptions& options) {
  // Block the signals in every thread (they inherit the mask) and take them here, synchronously.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  Server server(options);
  server.Start();
  LogInfo("ooc-shade serve: listening on http://" + server.host() + ":" + std::to_string(server.port()) +
          ", root " + fs::canonical(options.root).string());
  int sig = 0;
  sigwait(&set, &sig);
  const bool cancel = options.on_term == OnTerm::kCancel;
  LogInfo(std::string("ooc-shade serve: ") + (sig == SIGTERM ? "SIGTERM" : "SIGINT") + ": " +
          (cancel ? "cancelling" : "finishing") + " the running job, then exiting");
  server.Shutdown(options.on_term);
  return 0;
}

// --- the client ---------------------------------------------------------------------------------

namespace {

ExitCode ClassForStatus(int status) {
  if (status == 422) return ExitCode::kBadInput;
  if (status == 501) return ExitCode::kUnsupported;
  if (status == 507) return ExitCode::kResourceLimit;
  if (status >= 400 && status < 500) return ExitCode::kBadArguments;
  return ExitCode::kBadInput;
}

std::unique_ptr<httplib::Client> MakeClient(const ClientOptions& c) {
  auto cli = std::make_unique<httplib::Client>(c.server);
  if (!cli->is_valid()) ThrowBadArguments("--server " + c.server + ": expected http://HOST:PORT");
  cli->set_connection_timeout(5, 0);
  cli->set_read_timeout(60, 0);
  if (!c.token_file.empty()) cli->set_bearer_token_auth(ReadToken(c.token_file));
  return cli;
}

[[noreturn]] void ThrowHttp(const ClientOptions& c, int status, const std::string& body) {
  std::string message = "HTTP " + std::to_string(status);
  const json j = json::parse(body, nullptr, false);
  if (j.is_object() && j.contains("error") && j["error"].is_object())
    message +=
        " " + j["error"].value("code", std::string()) + ": " + j["error"].value("message", std::string());
  throw Error(ClassForStatus(status), c.server + ": " + message);
}

json Expect(const ClientOptions& c, const httplib::Result& r, std::initializer_list<int> ok) {
  if (!r) ThrowBadInput(c.server + ": cannot reach the server (" + httplib::to_string(r.error()) + ")");
  if (std::find(ok.begin(), ok.end(), r->status) == ok.end()) ThrowHttp(c, r->status, r->body);
  const json j = json::parse(r->body, nullptr, false);
  if (j.is_discarded()) ThrowBadInput(c.server + ": the answer is not JSON");
  return j;
}

void Download(const ClientOptions& c, httplib::Client& cli, const std::string& path, const fs::path& out) {
  const fs::path tmp = out.string() + ".part";
  std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
  if (!f) ThrowWriteFailure(out.string() + ": cannot write it");
  int status = 0;
  std::string error_body;
  const auto r = cli.Get(
      path,
      [&](const httplib::Response& response) {
        status = response.status;
        return true;
      },
      [&](const char* data, std::size_t n) {
        if (status != 200)
          error_body.append(data, n);
        else
          f.write(data, std::streamsize(n));
        return bool(f);
      });
  f.close();
  std::error_code ec;
  if (!r) {
    fs::remove(tmp, ec);
    ThrowBadInput(c.server + ": download of " + path + " failed (" + httplib::to_string(r.error()) + ")");
  }
  if (status != 200) {
    fs::remove(tmp, ec);
    ThrowHttp(c, status, error_body);
  }
  if (!f) ThrowWriteFailure(out.string() + ": cannot write it");
  fs::rename(tmp, out, ec);
  if (ec) ThrowWriteFailure(out.string() + ": " + ec.message());
}

}  // namespace

json SubmitJob(const ClientOptions& c, const json& job) {
  auto cli = MakeClient(c);
  return Expect(c, cli->Post("/v1/jobs", job.dump(), kJson), {202});
}

json GetJobStatus(const ClientOptions& c, const std::string& id) {
  auto cli = MakeClient(c);
  return Expect(c, cli->Get("/v1/jobs/" + id), {200});
}

json WaitForJob(const ClientOptions& c, const std::string& id, std::chrono::milliseconds interval) {
  auto cli = MakeClient(c);
  for (;;) {
    const json s = Expect(c, cli->Get("/v1/jobs/" + id), {200});
    const std::string state = s.value("state", std::string());
    if (state == "done" || state == "failed" || state == "cancelled") return s;
    std::this_thread::sleep_for(interval);
  }
}

void FetchJob(const ClientOptions& c, const std::string& id, const fs::path& out, const fs::path& stats) {
  auto cli = MakeClient(c);
  Download(c, *cli, "/v1/jobs/" + id + "/image", out);
  if (!stats.empty()) Download(c, *cli, "/v1/jobs/" + id + "/stats", stats);
}

}  // namespace ooc::shade
