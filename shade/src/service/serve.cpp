// `ooc-shade serve`: the HTTP/JSON rendering daemon (over http_server.cpp), and its shell client.
// The daemon survives any single bad job or request: everything a job throws is caught at the
// job boundary (job_queue.cpp), everything a handler throws becomes a 500 with a generic body.
#include "ooc/shade/service/serve.h"

#include <fcntl.h>
#include <httplib.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <thread>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/log.h"
#include "ooc/format/manifest.h"
#include "ooc/format/version.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/http_server.h"
#include "ooc/shade/service/job_options.h"
#include "ooc/shade/service/json_schema.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kJson = "application/json";
constexpr std::size_t kMaxTokenBytes = 4096;
constexpr int kHttpThreads = 2;  // event-driven: threads only spread the handlers' work

std::string ErrorBody(std::string_view code, std::string_view message, const std::string* pointer = nullptr) {
  json e = {{"code", code}, {"message", message}};
  if (pointer) e["pointer"] = *pointer;
  return json{{"error", e}}.dump();
}

void SendError(HttpResponse& res, int status, std::string_view code, std::string_view message) {
  res.status = status;
  res.content_type = kJson;
  res.body = ErrorBody(code, message);
}

HttpResponse MakeError(int status, std::string_view code, std::string_view message) {
  HttpResponse res;
  SendError(res, status, code, message);
  return res;
}

void SendJson(HttpResponse& res, const json& j, int indent = -1) {
  res.content_type = kJson;
  res.body = j.dump(indent);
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

// Opens the job's archive and its view's graph file beneath the root now, at POST, so the job
// reads these files whatever the paths name later. `relative` is the archive's canonical path
// under the root. A refused archive is an HTTP status; a graph file that cannot be used fails the
// job (bad_input), as a corrupt archive does: Render then finds graph_error where it would read it.
struct JobFiles {
  std::shared_ptr<OpenedFiles> files;
  int status = 0;  // 0 ok, else 403 or 404 for the archive
  std::string code, message;
};
JobFiles OpenJobFiles(int root_fd, const fs::path& relative, const std::string& shown,
                      const std::string& view) {
  JobFiles r;
  BeneathFile a = OpenRegularBeneath(root_fd, relative.string());
  if (a.error == BeneathError::kEscapes) {
    r.status = 403;
    r.code = "forbidden_path";
    r.message = "archive '" + shown + "': it resolves outside the root";
    return r;
  }
  if (a.error != BeneathError::kNone) {
    r.status = 404;
    r.code = "archive_not_found";
    r.message = "archive '" + shown + "': no such archive under the root (" + a.detail + ")";
    return r;
  }
  r.files = std::make_shared<OpenedFiles>();
  r.files->archive = std::move(a.fd);
  std::optional<ManifestView> entry;
  try {
    entry = FindManifestView(ReadManifest(ArchiveReader::FromFd(r.files->archive.get(), shown)), view);
  } catch (const Error&) {
    return r;  // a corrupt archive: Render reports it, reading the same descriptor
  }
  if (!entry || entry->graph_file.empty()) return r;  // Render reports it
  r.files->view_chunk = entry->view_chunk;
  const fs::path graph = (relative.parent_path() / entry->graph_file).lexically_normal();
  BeneathFile g = OpenRegularBeneath(root_fd, graph.string());
  const std::string what = "the archive's graph file for view '" + view + "' (" + entry->graph_file + ")";
  if (g.error == BeneathError::kNone)
    r.files->graph = std::move(g.fd);
  else if (g.error == BeneathError::kEscapes)
    r.files->graph_error = what + " lies outside the root";
  else if (g.error == BeneathError::kNotRegular)
    r.files->graph_error =
        what + " is " + (g.detail.rfind("a FIFO", 0) == 0 ? g.detail : "not a regular file");
  else
    r.files->graph_error = what + " cannot be opened: " + g.detail;
  return r;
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

namespace {

// A private folder (mode 0700) for the jobs' outputs, under $TMPDIR.
fs::path MakeWorkFolder() {
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = (tmp && *tmp ? std::string(tmp) : std::string("/tmp")) + "/ooc-shade-serve-XXXXXX";
  if (!::mkdtemp(templ.data())) ThrowWriteFailure("cannot create the daemon's private folder in " + templ);
  return templ;
}

void SendInvalidJob(HttpResponse& res, const std::string& pointer, const std::string& message) {
  res.status = 400;
  res.content_type = kJson;
  res.body = ErrorBody("invalid_job", message, &pointer);
}

}  // namespace

struct Server::Impl {
  ServeOptions options;
  fs::path root;              // canonical
  fs::path work;              // private temp folder (0700)
  std::string token;          // empty: no authentication
  JobQueue* queue = nullptr;  // the Server's, once it exists
  UniqueFd root_fd;           // the root, for OpenRegularBeneath
  std::unique_ptr<HttpServer> http;
  std::mutex shutdown_mutex;
  bool shut_down = false;

  JobError MapError(std::exception_ptr ep) const;
  JobRunner DefaultRunner() const;
  using Handler = void (Impl::*)(const HttpRequest&, HttpResponse&);
  struct Route {
    std::string method;
    std::regex path;
    Handler handler;
  };
  std::vector<Route> routes;
  void RegisterRoutes();
  // Finds the route; answers 404 when there is none.
  void Dispatch(HttpRequest& req, HttpResponse& res);

  // On the headers, before the body is read: false (401) unless the request carries the token
  // (or needs none).
  bool Authenticate(const HttpRequest& req, HttpResponse& res) const;
  // The routes of serve.h's table.
  void HandleSubmit(const HttpRequest& req, HttpResponse& res);
  void HandleStatus(const HttpRequest& req, HttpResponse& res);
  void HandleImage(const HttpRequest& req, HttpResponse& res);
  void HandleStats(const HttpRequest& req, HttpResponse& res);
  void HandleDelete(const HttpRequest& req, HttpResponse& res);
  void HandleHealth(const HttpRequest& req, HttpResponse& res);

  // The job the path names; answers 404 and returns nullopt when there is none.
  std::optional<JobSnapshot> FindJob(const HttpRequest& req, HttpResponse& res) const;
  // The job the path names when it is done; otherwise answers why there is no result.
  std::optional<JobSnapshot> FinishedJob(const HttpRequest& req, HttpResponse& res) const;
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

// Render on --device (the job's files were opened beneath the root at POST).
JobRunner Server::Impl::DefaultRunner() const {
  return [device = options.device](const RenderOptions& ro) {
    RenderOptions r = ro;
    r.device = device;
    return Render(r);
  };
}

void Server::Impl::RegisterRoutes() {
  routes = {
      {"GET", std::regex("/healthz"), &Impl::HandleHealth},
      {"POST", std::regex("/v1/jobs"), &Impl::HandleSubmit},
      {"GET", std::regex("/v1/jobs/([^/]+)"), &Impl::HandleStatus},
      {"GET", std::regex("/v1/jobs/([^/]+)/stats"), &Impl::HandleStats},
      {"GET", std::regex("/v1/jobs/([^/]+)/image"), &Impl::HandleImage},
      {"DELETE", std::regex("/v1/jobs/([^/]+)"), &Impl::HandleDelete},
  };
}

void Server::Impl::Dispatch(HttpRequest& req, HttpResponse& res) {
  // HEAD is GET without the body (the server drops it).
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  std::smatch m;
  for (const Route& r : routes)
    if (r.method == method && std::regex_match(req.path, m, r.path)) {
      for (std::size_t i = 0; i < m.size(); ++i) req.matches.push_back(m[i].str());
      return (this->*r.handler)(req, res);
    }
  SendError(res, 404, "not_found", "no such endpoint");
}

bool Server::Impl::Authenticate(const HttpRequest& req, HttpResponse& res) const {
  if (token.empty() || req.path == "/healthz") return true;
  const std::string auth = req.Header("authorization");
  const std::string_view prefix = "Bearer ";
  if (auth.size() > prefix.size() && auth.compare(0, prefix.size(), prefix) == 0 &&
      ConstantTimeEquals(std::string_view(auth).substr(prefix.size()), token))
    return true;
  res.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"ooc-shade\"");
  SendError(res, 401, "unauthorized", "a valid 'Authorization: Bearer TOKEN' header is required");
  return false;
}

void Server::Impl::HandleSubmit(const HttpRequest& req, HttpResponse& res) {
  // nlohmann's lexer ends the input at a NUL byte, so "{...}\0garbage" would parse while any
  // other trailing bytes are refused; JSON text holds no raw NUL.
  if (const std::size_t nul = req.body.find('\0'); nul != std::string::npos)
    return SendError(res, 400, "bad_json",
                     "the body has a NUL byte at offset " + std::to_string(nul) + " (JSON text has none)");
  const json job = json::parse(req.body, nullptr, false);
  if (job.is_discarded()) return SendError(res, 400, "bad_json", "the body is not valid JSON");
  if (auto v = JsonSchema::Builtin("job").Validate(job)) {
    const std::string where = v->pointer.empty() ? "the job" : v->pointer;
    return SendInvalidJob(res, v->pointer, where + " " + v->message);
  }
  const std::string archive = job["archive"].get<std::string>();
  const ArchivePath a = ResolveArchive(root, archive);
  if (a.status) return SendError(res, a.status, a.code, a.message);
  // ResolveArchive gave the answers for the path as it is now; the descriptors make it stay so.
  JobFiles files = OpenJobFiles(root_fd.get(), a.path.lexically_relative(root), archive,
                                job.value("view", std::string("main")));
  if (files.status) return SendError(res, files.status, files.code, files.message);
  RenderOptions o;
  o.archive = a.path;
  o.opened = std::move(files.files);
  if (auto wrong = ReadJobFields(job, o)) return SendInvalidJob(res, wrong->pointer, wrong->message);
  std::string id;
  switch (queue->Submit(std::move(o), archive, &id)) {
    case JobQueue::SubmitResult::kAccepted:
      res.status = 202;
      res.headers.emplace_back("Location", "/v1/jobs/" + id);
      SendJson(res, json{{"id", id}});
      return;
    case JobQueue::SubmitResult::kQueueFull: {
      const double wait = std::ceil(queue->MeanRenderSeconds());
      res.headers.emplace_back("Retry-After", std::to_string(std::max(1, int(std::min(wait, 3600.0)))));
      return SendError(res, 429, "queue_full", "the job queue is full; retry later");
    }
    case JobQueue::SubmitResult::kShuttingDown:
      return SendError(res, 503, "shutting_down", "the daemon is shutting down");
  }
}

std::optional<JobSnapshot> Server::Impl::FindJob(const HttpRequest& req, HttpResponse& res) const {
  auto snap = queue->Get(req.matches[1]);
  if (!snap) SendError(res, 404, "not_found", "no such job");
  return snap;
}

std::optional<JobSnapshot> Server::Impl::FinishedJob(const HttpRequest& req, HttpResponse& res) const {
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

void Server::Impl::HandleStatus(const HttpRequest& req, HttpResponse& res) {
  if (auto snap = FindJob(req, res)) SendJson(res, StatusJson(*snap));
}

void Server::Impl::HandleStats(const HttpRequest& req, HttpResponse& res) {
  if (auto snap = FinishedJob(req, res)) SendJson(res, snap->stats, 2);
}

void Server::Impl::HandleImage(const HttpRequest& req, HttpResponse& res) {
  auto snap = FinishedJob(req, res);
  if (!snap) return;
  // The open descriptor keeps the file readable even if the job is deleted or expires meanwhile.
  UniqueFd file(::open(snap->image.c_str(), O_RDONLY | O_CLOEXEC));
  if (!file) return SendError(res, 404, "not_found", "the job's image is gone");
  res.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + snap->id + ".exr\"");
  res.content_type = "image/x-exr";
  res.file = std::move(file);
}

void Server::Impl::HandleDelete(const HttpRequest& req, HttpResponse& res) {
  const std::string id = req.matches[1];
  switch (queue->Cancel(id)) {
    case JobQueue::CancelResult::kNotFound:
      return SendError(res, 404, "not_found", "no such job");
    case JobQueue::CancelResult::kDeleted:
      res.status = 204;
      return;
    case JobQueue::CancelResult::kCancelled:
      if (auto snap = queue->Get(id)) SendJson(res, StatusJson(*snap));
      return;
  }
}

void Server::Impl::HandleHealth(const HttpRequest&, HttpResponse& res) {
  const json h = {{"status", "ok"},
                  {"version", OOC_VERSION_STRING},
                  {"queued", queue->queued()},
                  {"running", queue->running()}};
  SendJson(res, h);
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
  const HttpLimits& l = opts.limits;
  if (l.max_body_bytes == 0 || l.max_header_bytes < 1024 || l.max_connections == 0 ||
      l.max_connections_per_client == 0 || l.request_timeout.count() <= 0)
    ThrowBadArguments("the HTTP limits must be positive (--max-header-bytes at least 1024)");
  s.root_fd = OpenDirectory(s.root.string());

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
  s.RegisterRoutes();

  host_ = host;
  HttpHandlers handlers;
  handlers.gate = [&s](const HttpRequest& req, HttpResponse& res) { return s.Authenticate(req, res); };
  handlers.handle = [&s](HttpRequest& req, HttpResponse& res) { s.Dispatch(req, res); };
  handlers.error = MakeError;
  try {
    s.http = std::make_unique<HttpServer>(host, port, opts.limits, std::move(handlers));
  } catch (const Error&) {
    queue_.reset();
    fs::remove_all(s.work, ec);
    ThrowWriteFailure("--listen " + opts.listen + ": cannot bind (in use, or not an address of this host)");
  }
  port_ = s.http->port();
}

void Server::Start() {
  impl_->http->Start(kHttpThreads);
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
  impl_->http->Stop();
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
  CheckRegularOutput(out, "download");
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
