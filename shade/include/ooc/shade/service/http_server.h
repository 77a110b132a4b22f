// The HTTP/1.1 layer of `ooc-shade serve`: an event-driven server (Boost.Beast on Asio, a few
// threads for any number of connections) that enforces its limits before a handler runs.
//
// Every request gets a deadline from the moment the server starts waiting for it (idle keep-alive,
// headers and body together); headers and bodies (chunked included) are capped as they arrive,
// and connections are capped in all and per client address. docs/serve.md has the numbers.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ooc/format/open_beneath.h"

namespace ooc::shade {

struct HttpLimits {
  std::size_t max_header_bytes = 16 * 1024;          // request line + headers; beyond: 431
  std::size_t max_body_bytes = 64 * 1024;            // beyond (chunked or not): 413
  std::size_t max_connections = 1024;                // open at once; beyond: 503 and close
  std::size_t max_connections_per_client = 256;      // per client IP address; beyond: 429 and close
  std::chrono::milliseconds request_timeout{10000};  // wait + headers + body; beyond: close
  std::chrono::milliseconds write_timeout{10000};    // a response write that makes no progress
};

struct HttpRequest {
  std::string method;                          // "GET", "POST", ...
  std::string path;                            // the target without its query
  std::map<std::string, std::string> headers;  // names lower-case
  std::string body;                            // empty when the gate refused before reading it
  std::vector<std::string> matches;            // filled by the router (serve.cpp)
  std::string Header(const std::string& lower_name) const;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  UniqueFd file;  // when set: the body is this file, streamed (body is ignored)
};

// Builds an error answer (schemas/error.json) for the refusals the server makes itself.
using HttpErrorMaker =
    std::function<HttpResponse(int status, std::string_view code, std::string_view message)>;

struct HttpHandlers {
  // Runs on the headers, before the body is read; returns false with `res` filled to refuse
  // (the body is then never read and the connection closes).
  std::function<bool(const HttpRequest& head, HttpResponse& res)> gate;
  // Answers a complete request. Whatever it throws becomes a 500 `internal`.
  std::function<void(HttpRequest& req, HttpResponse& res)> handle;
  HttpErrorMaker error;
};

class HttpServer {
 public:
  // Binds host:port (port 0: any free port). Throws ooc::Error kWriteFailure when it cannot.
  HttpServer(const std::string& host, int port, HttpLimits limits, HttpHandlers handlers);
  // Stops (if running) and closes every connection.
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  int port() const;
  // Starts `threads` threads answering requests.
  void Start(int threads = 2);
  // Stops accepting and answering; open connections are dropped. Idempotent.
  void Stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ooc::shade
