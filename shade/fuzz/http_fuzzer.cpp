// libFuzzer target: raw bytes from a hostile client to `ooc-shade serve`, through a loopback
// socket into a live Server (the Beast parser, the limits, the router, authentication, the job
// reader and the queue, with a runner that renders nothing).
//
// Each input is sent on one connection, which is then half-closed; the server must answer and
// close within its request deadline. Findings, besides a crash or a sanitizer report:
// * an answer that is not a sequence of well-formed HTTP/1.1 responses;
// * a status the API never gives, or a 500 (a handler threw something it should have mapped);
// * an error answer whose body is not schemas/error.json;
// * a connection still open 3 s after the input ended (a hang: the deadline is 300 ms).
//
// OOC_HTTP_FUZZ_ROOT names a --root with real archives to reach the jobs' archive checks; by
// default the root holds only files that are not archives.
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "ooc/shade/service/json_schema.h"
#include "ooc/shade/service/serve.h"

namespace {

namespace fs = std::filesystem;
namespace http = boost::beast::http;

[[noreturn]] void Finding(const std::string& what, const std::string& answer) {
  std::fprintf(stderr, "http_fuzzer finding: %s\n--- answer (%zu bytes) ---\n%.2000s\n", what.c_str(),
               answer.size(), answer.c_str());
  std::abort();
}

struct Daemon {
  fs::path scratch;
  std::unique_ptr<ooc::shade::Server> server;
};

Daemon& Get() {
  static Daemon* d = [] {
    auto* out = new Daemon;
    char tmpl[] = "/tmp/ooc_http_fuzz_XXXXXX";
    out->scratch = ::mkdtemp(tmpl);
    ooc::shade::ServeOptions o;
    if (const char* root = std::getenv("OOC_HTTP_FUZZ_ROOT")) {
      o.root = root;
    } else {
      o.root = out->scratch / "root";
      fs::create_directories(o.root / "sub");
      std::ofstream(o.root / "not_an_archive.ooc") << "OOCARCH garbage";
      std::ofstream(o.root / "sub" / "empty.ooc");
    }
    o.token_file = out->scratch / "token";
    std::ofstream(o.token_file) << "fuzz";  // the seeds send "Authorization: Bearer fuzz"
    o.listen = "127.0.0.1:0";
    o.max_queue = 4;
    o.result_ttl = std::chrono::seconds(2);
    o.limits.request_timeout = std::chrono::milliseconds(300);
    o.limits.write_timeout = std::chrono::milliseconds(1000);
    o.runner = [](const ooc::shade::RenderOptions&) { return nlohmann::json{{"fake", true}}; };
    out->server = std::make_unique<ooc::shade::Server>(std::move(o));
    out->server->Start();
    return out;
  }();
  return *d;
}

int Connect(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(std::uint16_t(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  int rc = fd < 0 ? -1 : ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  if (rc != 0 && errno == EINTR) {
    // libFuzzer's -timeout alarm interrupted it; the connection goes on: wait for its outcome.
    pollfd p{fd, POLLOUT, 0};
    while ((rc = ::poll(&p, 1, 1000)) < 0 && errno == EINTR) {
    }
    int err = 0;
    socklen_t len = sizeof err;
    rc = rc == 1 && ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) == 0 && err == 0 ? 0 : -1;
    errno = err ? err : errno;
  }
  if (rc != 0) {
    std::perror("http_fuzzer: connect");
    std::abort();  // the daemon stopped listening: a finding too
  }
  return fd;
}

// Sends `data` while draining what the server answers (it may answer before reading it all),
// half-closes, and reads until the server closes. False when it is still open after `limit`.
bool Exchange(int fd, const std::uint8_t* data, std::size_t size, std::string& answer,
              std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  std::size_t sent = 0;
  bool half_closed = false;
  char buf[16384];
  while (std::chrono::steady_clock::now() < end) {
    if (sent == size && !half_closed) {
      ::shutdown(fd, SHUT_WR);
      half_closed = true;
    }
    pollfd p{fd, short(POLLIN | (half_closed ? 0 : POLLOUT)), 0};
    if (::poll(&p, 1, 20) <= 0) continue;
    if (p.revents & (POLLIN | POLLHUP | POLLERR)) {
      const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n == 0) return true;
      if (n < 0) {
        if (errno == EAGAIN || errno == EINTR) continue;
        return true;  // reset: the server dropped the connection, which it may
      }
      answer.append(buf, std::size_t(n));
    }
    if (!half_closed && (p.revents & POLLOUT)) {
      const ssize_t n = ::send(fd, data + sent, size - sent, MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n > 0)
        sent += std::size_t(n);
      else if (n < 0 && errno != EAGAIN && errno != EINTR)
        half_closed = true;  // peer closed
    }
  }
  return false;
}

// Every response in `answer`, in order: well formed, a status the API gives, error bodies valid.
void CheckAnswer(const std::string& answer) {
  static const std::set<unsigned> kStatuses = {100, 200, 202, 204, 400, 401, 403, 404,
                                               405, 409, 413, 422, 429, 431, 503, 507};
  boost::beast::flat_buffer buffer;
  buffer.commit(boost::asio::buffer_copy(buffer.prepare(answer.size()), boost::asio::buffer(answer)));
  while (buffer.size() > 0) {
    http::response_parser<http::string_body> parser;
    parser.body_limit(64 << 20);
    parser.eager(true);
    boost::beast::error_code ec;
    while (!parser.is_done()) {
      const std::size_t used = parser.put(buffer.data(), ec);
      buffer.consume(used);
      if (ec == http::error::need_more) {
        // A file body cut short by the close is fine only for a download (the server gave up on
        // a slow reader); anything else must be complete.
        if (parser.is_header_done() && parser.get().result_int() == 200) return;
        Finding("a truncated response", answer);
      }
      if (ec) Finding("a malformed response: " + ec.message(), answer);
      if (used == 0 && !parser.is_done()) Finding("a response parser stuck", answer);
    }
    const auto& res = parser.get();
    const unsigned status = res.result_int();
    if (!kStatuses.count(status)) Finding("status " + std::to_string(status), answer);
    if (status >= 400) {
      const nlohmann::json body = nlohmann::json::parse(res.body(), nullptr, false);
      if (body.is_discarded()) Finding("an error body that is not JSON", answer);
      if (ooc::shade::JsonSchema::Builtin("error").Validate(body))
        Finding("an error body that is not schemas/error.json", answer);
    }
    if (status == 100) continue;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Daemon& d = Get();
  const int fd = Connect(d.server->port());
  std::string answer;
  const bool closed = Exchange(fd, data, size, answer, std::chrono::milliseconds(3000));
  ::close(fd);
  if (!closed) Finding("the connection stayed open 3 s after the request ended", answer);
  CheckAnswer(answer);
  return 0;
}
