// HttpServer over Boost.Beast: one coroutine per connection on a strand, so an idle or trickling
// client costs a socket and a buffer, never a thread. Limits are enforced by Beast's parser as
// bytes arrive (header_limit, body_limit: a chunked body is counted chunk by chunk) and by the
// stream's deadline, which is set once per request and not extended by activity, so a client
// sending a byte every second still runs out of time.
#include "ooc/shade/service/http_server.h"

#include <sys/socket.h>

// GCC 12 mistakes Asio 1.18's coroutine frame allocator (a sized operator delete paired with its
// own operator new) for a mismatch; the pairing is Asio's and correct.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <algorithm>
#include <atomic>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cctype>
#include <mutex>
#include <sstream>
#include <thread>

#include "ooc/format/error.h"
#include "ooc/format/log.h"

namespace ooc::shade {
namespace {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = net::ip::tcp;
using net::awaitable;

// Serializes a refusal written straight to a fresh socket (no coroutine, no buffer kept).
std::string Serialize(const HttpResponse& r) {
  http::response<http::string_body> res{http::int_to_status(unsigned(r.status)), 11};
  res.set(http::field::content_type, r.content_type);
  res.set(http::field::connection, "close");
  for (const auto& [k, v] : r.headers) res.set(k, v);
  res.body() = r.body;
  res.prepare_payload();
  std::ostringstream out;
  out << res;
  return out.str();
}

}  // namespace

std::string HttpRequest::Header(const std::string& lower_name) const {
  const auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

struct HttpServer::Impl {
  HttpLimits limits;
  HttpHandlers handlers;
  std::mutex mutex;                               // guards the counts
  std::size_t open = 0;                           // connections open now
  std::map<std::string, std::size_t> per_client;  // by address
  std::vector<std::thread> threads;
  bool stopped = false;
  int port = 0;
  net::io_context io;  // last: destroyed first, so connection frames release their counts above
  tcp::acceptor acceptor{io};

  // A connection's place in the counts, released when its coroutine ends.
  struct Ticket {
    Impl* impl;
    std::string client;
    ~Ticket() {
      std::lock_guard lock(impl->mutex);
      --impl->open;
      if (--impl->per_client[client] == 0) impl->per_client.erase(client);
    }
  };

  awaitable<void> Accept();
  awaitable<void> Session(tcp::socket socket, std::shared_ptr<Ticket> ticket);
  // Refuses a connection beyond the limits without giving it a coroutine: one non-blocking send.
  void Refuse(tcp::socket& socket, int status, std::string_view code, std::string_view message);
  HttpResponse Answer(HttpRequest& req);
};

void HttpServer::Impl::Refuse(tcp::socket& socket, int status, std::string_view code,
                              std::string_view message) {
  HttpResponse r = handlers.error(status, code, message);
  if (status == 503 || status == 429) r.headers.emplace_back("Retry-After", "1");
  const std::string bytes = Serialize(r);
  [[maybe_unused]] const ssize_t n =
      ::send(socket.native_handle(), bytes.data(), bytes.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  beast::error_code ec;
  socket.shutdown(tcp::socket::shutdown_both, ec);
  socket.close(ec);
}

awaitable<void> HttpServer::Impl::Accept() {
  for (;;) {
    beast::error_code ec;
    tcp::socket socket =
        co_await acceptor.async_accept(net::make_strand(io), net::redirect_error(net::use_awaitable, ec));
    if (ec == net::error::operation_aborted || !acceptor.is_open()) co_return;
    if (ec) continue;  // e.g. EMFILE: the client is dropped, the server goes on
    const std::string client = socket.remote_endpoint(ec).address().to_string();
    if (ec) continue;
    int refuse = 0;
    {
      std::lock_guard lock(mutex);
      if (open >= limits.max_connections)
        refuse = 503;
      else if (per_client[client] >= limits.max_connections_per_client)
        refuse = 429;
      else {
        ++open;
        ++per_client[client];
      }
      if (refuse && per_client[client] == 0) per_client.erase(client);
    }
    if (refuse == 503) {
      Refuse(socket, 503, "too_many_connections", "the daemon has too many open connections; retry later");
      continue;
    }
    if (refuse == 429) {
      Refuse(socket, 429, "too_many_connections", "this client has too many open connections");
      continue;
    }
    std::shared_ptr<Ticket> ticket(new Ticket{this, client});  // counted above
    auto executor = socket.get_executor();
    net::co_spawn(executor, Session(std::move(socket), std::move(ticket)), net::detached);
  }
}

HttpResponse HttpServer::Impl::Answer(HttpRequest& req) {
  HttpResponse res;
  try {
    handlers.handle(req, res);
  } catch (const std::exception& e) {
    LogWarn(std::string("request failed: ") + e.what());
    res = handlers.error(500, "internal", "internal error");
  } catch (...) {
    res = handlers.error(500, "internal", "internal error");
  }
  return res;
}

// `ticket` lives in the coroutine frame: the connection counts as open until the frame ends.
awaitable<void> HttpServer::Impl::Session(tcp::socket socket,
                                          [[maybe_unused]] std::shared_ptr<Ticket> ticket) {
  beast::tcp_stream stream(std::move(socket));
  // The buffer can never hold more than one request's allowed bytes (plus chunk framing).
  beast::flat_buffer buffer(limits.max_header_bytes + limits.max_body_bytes + 4096);
  auto token = [](beast::error_code& ec) { return net::redirect_error(net::use_awaitable, ec); };
  auto send = [&](HttpResponse r, bool keep_alive) -> awaitable<bool> {
    beast::error_code ec;
    http::response<http::string_body> head{http::int_to_status(unsigned(r.status)), 11};
    head.set(http::field::content_type, r.content_type);
    for (const auto& [k, v] : r.headers) head.set(k, v);
    head.keep_alive(keep_alive);
    if (!r.file) {
      head.body() = std::move(r.body);
      head.prepare_payload();
      stream.expires_after(limits.write_timeout);
      co_await http::async_write(stream, head, token(ec));
      co_return !ec;
    }
    http::response<http::file_body> res{std::move(head.base())};
    beast::file_posix file;
    file.native_handle(r.file.release());
    res.body().reset(std::move(file), ec);
    if (ec) co_return false;
    res.prepare_payload();
    http::response_serializer<http::file_body> sr{res};
    // A deadline per write, not per download: a slow but moving client gets the whole file.
    while (!sr.is_done()) {
      stream.expires_after(limits.write_timeout);
      co_await http::async_write_some(stream, sr, token(ec));
      if (ec) co_return false;
    }
    co_return true;
  };

  for (;;) {
    http::request_parser<http::string_body> parser;
    parser.header_limit(std::uint32_t(limits.max_header_bytes));
    parser.body_limit(limits.max_body_bytes);
    beast::error_code ec;
    stream.expires_after(limits.request_timeout);
    co_await http::async_read_header(stream, buffer, parser, token(ec));
    if (ec == http::error::header_limit || ec == http::error::buffer_overflow) {
      co_await send(handlers.error(431, "headers_too_large", "the request headers are too large"), false);
      break;
    }
    if (ec == http::error::body_limit) {  // a Content-Length over the limit
      co_await send(handlers.error(413, "payload_too_large", "the request body is too large"), false);
      break;
    }
    if (ec == beast::error::timeout || ec == http::error::end_of_stream || ec == net::error::eof) break;
    if (ec) {
      co_await send(handlers.error(400, "bad_request", "bad request"), false);
      break;
    }
    const auto& h = parser.get();
    HttpRequest req;
    req.method = std::string(h.method_string());
    const std::string_view target(h.target().data(), h.target().size());
    req.path = std::string(target.substr(0, target.find('?')));
    for (const auto& f : h) {
      std::string name(f.name_string());
      std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
      req.headers[name] = std::string(f.value());
    }
    HttpResponse refusal;
    if (handlers.gate && !handlers.gate(req, refusal)) {
      co_await send(std::move(refusal), false);  // the body stays unread: close
      break;
    }
    if (h[http::field::expect] == "100-continue") {
      http::response<http::empty_body> cont{http::status::continue_, 11};
      co_await http::async_write(stream, cont, token(ec));
      if (ec) break;
    }
    if (!parser.is_done()) co_await http::async_read(stream, buffer, parser, token(ec));
    if (ec == http::error::body_limit || ec == http::error::buffer_overflow) {
      co_await send(handlers.error(413, "payload_too_large", "the request body is too large"), false);
      break;
    }
    if (ec == beast::error::timeout) break;
    if (ec) {
      co_await send(handlers.error(400, "bad_request", "bad request"), false);
      break;
    }
    const bool keep_alive = parser.get().keep_alive();
    req.body = std::move(parser.get().body());
    if (!co_await send(Answer(req), keep_alive) || !keep_alive) break;
  }
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_send, ec);
  stream.close();
}

HttpServer::HttpServer(const std::string& host, int port, HttpLimits limits, HttpHandlers handlers)
    : impl_(std::make_unique<Impl>()) {
  impl_->limits = limits;
  impl_->handlers = std::move(handlers);
  beast::error_code ec;
  const auto address = net::ip::make_address(host == "localhost" ? "127.0.0.1" : host, ec);
  auto fail = [&] {
    ThrowWriteFailure(host + ":" + std::to_string(port) +
                      ": cannot bind (in use, or not an address of this host)");
  };
  if (ec) fail();
  const tcp::endpoint endpoint(address, std::uint16_t(port));
  tcp::acceptor& a = impl_->acceptor;
  a.open(endpoint.protocol(), ec);
  if (!ec) a.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) a.bind(endpoint, ec);
  if (!ec) a.listen(net::socket_base::max_listen_connections, ec);
  if (ec) fail();
  impl_->port = a.local_endpoint().port();
}

HttpServer::~HttpServer() { Stop(); }

int HttpServer::port() const { return impl_->port; }

void HttpServer::Start(int threads) {
  net::co_spawn(impl_->io, impl_->Accept(), net::detached);
  for (int i = 0; i < std::max(1, threads); ++i) impl_->threads.emplace_back([this] { impl_->io.run(); });
}

void HttpServer::Stop() {
  if (impl_->stopped) return;
  impl_->stopped = true;
  net::post(impl_->io, [this] {
    beast::error_code ec;
    impl_->acceptor.close(ec);
  });
  impl_->io.stop();
  for (auto& t : impl_->threads) t.join();
  impl_->threads.clear();
}

}  // namespace ooc::shade
