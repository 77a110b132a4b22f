// The daemon's HTTP layer (HttpServer, Boost.Beast) against libmicrohttpd under the loads that
// took the old thread-pool server down, side by side in one run. Each server runs in its own
// child process (so its memory is its own) with the same limits: 16 KiB of headers, 64 KiB of
// body, 2 threads, 2 s per request (Beast: a deadline per request; microhttpd: an idle timeout,
// the only kind it has). The parent is the client:
//
//   throughput  4 keep-alive clients GET /healthz as fast as they can      -> req/s, p50, p99
//   trickle     200 clients send one header byte every 200 ms (slowloris) while a probe opens
//               a fresh connection for GET /healthz every 50 ms            -> probe p50/p99/max,
//               failed probes, tricklers still connected after 6 s, server peak RSS
//   idle        1000 connections that send nothing, then probes            -> probe p99, RSS
//   flood       POST 64 MiB chunked to a route with a 64 KiB limit        -> answer, time, RSS
//
// Prints one JSON object; docs/serve.md has a run. Built only where libmicrohttpd-dev is
// installed (a bench dependency, not the product's).
//
//   ./build/http_server_bench [--seconds 3]
#include <arpa/inet.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "ooc/shade/service/http_server.h"

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr std::size_t kHeaderLimit = 16 * 1024;
constexpr std::size_t kBodyLimit = 64 * 1024;
constexpr int kThreads = 2;
constexpr int kRequestSeconds = 2;
const char kHealth[] = "{\"status\":\"ok\"}";

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// --- the two servers (in the child) ------------------------------------------------------

[[noreturn]] void RunBeast(int ready_fd) {
  ooc::shade::HttpLimits limits;
  limits.max_header_bytes = kHeaderLimit;
  limits.max_body_bytes = kBodyLimit;
  limits.max_connections = 4096;
  limits.max_connections_per_client = 4096;
  limits.request_timeout = std::chrono::seconds(kRequestSeconds);
  ooc::shade::HttpHandlers h;
  h.handle = [](ooc::shade::HttpRequest&, ooc::shade::HttpResponse& res) { res.body = kHealth; };
  h.error = [](int status, std::string_view code, std::string_view) {
    ooc::shade::HttpResponse r;
    r.status = status;
    r.body = "{\"error\":{\"code\":\"" + std::string(code) + "\",\"message\":\"refused\"}}";
    return r;
  };
  ooc::shade::HttpServer server("127.0.0.1", 0, limits, h);
  server.Start(kThreads);
  const int port = server.port();
  [[maybe_unused]] auto n = ::write(ready_fd, &port, sizeof port);
  for (;;) ::pause();
}

struct MhdUpload {
  std::size_t bytes = 0;
  bool refused = false;
};

MHD_Result MhdAnswer(void*, MHD_Connection* c, const char*, const char*, const char*, const char*,
                     size_t* upload_size, void** state) {
  auto* up = static_cast<MhdUpload*>(*state);
  if (!up) {  // headers only: the first call
    *state = new MhdUpload;
    return MHD_YES;
  }
  if (*upload_size) {  // a piece of the body: count it, refuse past the limit
    up->bytes += *upload_size;
    *upload_size = 0;
    if (up->bytes <= kBodyLimit || up->refused) return MHD_YES;
    up->refused = true;
    static const char kTooLarge[] = "{\"error\":{\"code\":\"payload_too_large\",\"message\":\"refused\"}}";
    MHD_Response* r = MHD_create_response_from_buffer(sizeof kTooLarge - 1, const_cast<char*>(kTooLarge),
                                                      MHD_RESPMEM_PERSISTENT);
    MHD_add_response_header(r, "Connection", "close");
    const MHD_Result q = MHD_queue_response(c, 413, r);
    MHD_destroy_response(r);
    return q;
  }
  if (up->refused) return MHD_YES;
  MHD_Response* r =
      MHD_create_response_from_buffer(sizeof kHealth - 1, const_cast<char*>(kHealth), MHD_RESPMEM_PERSISTENT);
  MHD_add_response_header(r, "Content-Type", "application/json");
  const MHD_Result q = MHD_queue_response(c, 200, r);
  MHD_destroy_response(r);
  return q;
}

void MhdDone(void*, MHD_Connection*, void** state, MHD_RequestTerminationCode) {
  delete static_cast<MhdUpload*>(*state);
  *state = nullptr;
}

[[noreturn]] void RunMhd(int ready_fd) {
  MHD_Daemon* d = MHD_start_daemon(
      MHD_USE_EPOLL_INTERNAL_THREAD | MHD_USE_INTERNAL_POLLING_THREAD, 0, nullptr, nullptr, &MhdAnswer,
      nullptr, MHD_OPTION_THREAD_POOL_SIZE, unsigned(kThreads), MHD_OPTION_CONNECTION_LIMIT, unsigned(4096),
      MHD_OPTION_PER_IP_CONNECTION_LIMIT, unsigned(4096), MHD_OPTION_CONNECTION_TIMEOUT,
      unsigned(kRequestSeconds), MHD_OPTION_CONNECTION_MEMORY_LIMIT, size_t(kHeaderLimit + 4096),
      MHD_OPTION_NOTIFY_COMPLETED, &MhdDone, nullptr, MHD_OPTION_END);
  if (!d) {
    std::fprintf(stderr, "http_server_bench: MHD_start_daemon failed\n");
    std::_Exit(1);
  }
  const int port = MHD_get_daemon_info(d, MHD_DAEMON_INFO_BIND_PORT)->port;
  [[maybe_unused]] auto n = ::write(ready_fd, &port, sizeof port);
  for (;;) ::pause();
}

struct Child {
  pid_t pid = -1;
  int port = 0;
};

Child Spawn(bool beast) {
  int p[2];
  if (::pipe(p) != 0) std::abort();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(p[0]);
    beast ? RunBeast(p[1]) : RunMhd(p[1]);
  }
  ::close(p[1]);
  Child c{pid, 0};
  if (::read(p[0], &c.port, sizeof c.port) != sizeof c.port) std::abort();
  ::close(p[0]);
  return c;
}

// VmRSS / VmHWM of `pid` in MiB.
double RssMiB(pid_t pid, const char* field) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(field, 0) == 0) return std::atof(line.c_str() + std::strlen(field)) / 1024.0;
  return 0;
}

// --- the client -----------------------------------------------------------------------------

int Connect(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(std::uint16_t(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool SendAll(int fd, const std::string& s) {
  std::size_t sent = 0;
  while (sent < s.size()) {
    const ssize_t n = ::send(fd, s.data() + sent, s.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += std::size_t(n);
  }
  return true;
}

// Reads one response to a GET (headers and a Content-Length body) within `limit`; returns its
// status or 0.
int ReadResponse(int fd, std::chrono::milliseconds limit) {
  const auto end = Clock::now() + limit;
  std::string got;
  char buf[4096];
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, std::size_t(n));
    const std::size_t head_end = got.find("\r\n\r\n");
    if (head_end == std::string::npos) continue;
    std::size_t length = 0;
    for (const char* key : {"Content-Length: ", "content-length: "}) {
      const std::size_t k = got.find(key);
      if (k != std::string::npos && k < head_end)
        length = std::strtoul(got.c_str() + k + std::strlen(key), nullptr, 10);
    }
    if (got.size() >= head_end + 4 + length) return std::atoi(got.c_str() + 9);
  }
  return 0;
}

const std::string kGet = "GET /healthz HTTP/1.1\r\nHost: bench\r\n\r\n";

json Throughput(int port, double seconds) {
  std::vector<std::vector<double>> lat(4);
  std::atomic<long> failures{0};
  const auto end =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  std::vector<std::thread> clients;
  for (int t = 0; t < 4; ++t)
    clients.emplace_back([&, t] {
      int fd = Connect(port);
      while (Clock::now() < end) {
        if (fd < 0) fd = Connect(port);
        const auto t0 = Clock::now();
        if (fd < 0 || !SendAll(fd, kGet) || ReadResponse(fd, std::chrono::milliseconds(2000)) != 200) {
          ++failures;
          if (fd >= 0) ::close(fd);
          fd = -1;
          continue;
        }
        lat[t].push_back(Ms(Clock::now() - t0));
      }
      if (fd >= 0) ::close(fd);
    });
  for (auto& c : clients) c.join();
  std::vector<double> all;
  for (auto& l : lat) all.insert(all.end(), l.begin(), l.end());
  std::sort(all.begin(), all.end());
  auto pct = [&](double p) { return all.empty() ? 0.0 : all[std::size_t(p * double(all.size() - 1))]; };
  return {{"requests_per_s", double(all.size()) / seconds},
          {"p50_ms", pct(0.5)},
          {"p99_ms", pct(0.99)},
          {"failures", failures.load()}};
}

// Probes with a fresh connection every 50 ms for `seconds`; returns latencies (ms, 2 s = failed).
json Probe(int port, double seconds) {
  std::vector<double> lat;
  int failed = 0;
  const auto end =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < end) {
    const auto t0 = Clock::now();
    const int fd = Connect(port);
    const int status = fd >= 0 && SendAll(fd, kGet) ? ReadResponse(fd, std::chrono::milliseconds(2000)) : 0;
    if (fd >= 0) ::close(fd);
    if (status != 200) ++failed;
    lat.push_back(status == 200 ? Ms(Clock::now() - t0) : 2000.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double p) { return lat.empty() ? 0.0 : lat[std::size_t(p * double(lat.size() - 1))]; };
  return {{"probes", lat.size()},
          {"failed", failed},
          {"p50_ms", pct(0.5)},
          {"p99_ms", pct(0.99)},
          {"max_ms", lat.empty() ? 0.0 : lat.back()}};
}

// Whether the server has closed `fd` (EOF or reset) without blocking.
bool Closed(int fd) {
  char c;
  const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
  return n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
}

json Trickle(const Child& s) {
  const int kClients = 200;
  std::vector<int> fds;
  for (int i = 0; i < kClients; ++i) fds.push_back(Connect(s.port));
  std::atomic<bool> stop{false};
  std::thread trickler([&] {
    const std::string head = "GET /healthz HTTP/1.1\r\nHost: bench\r\nX-Slow: " + std::string(4096, 'a');
    for (std::size_t k = 0; k < head.size() && !stop; ++k) {
      for (int fd : fds)
        if (fd >= 0) ::send(fd, &head[k], 1, MSG_NOSIGNAL | MSG_DONTWAIT);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  json probe = Probe(s.port, 6.0);
  stop = true;
  trickler.join();
  int open = 0;
  for (int fd : fds) {
    if (fd >= 0 && !Closed(fd)) ++open;
    if (fd >= 0) ::close(fd);
  }
  probe["tricklers_still_connected"] = open;
  probe["tricklers"] = kClients;
  probe["server_peak_rss_mib"] = RssMiB(s.pid, "VmHWM:");
  return probe;
}

json Idle(const Child& s) {
  const double before = RssMiB(s.pid, "VmRSS:");
  std::vector<int> fds;
  for (int i = 0; i < 1000; ++i) fds.push_back(Connect(s.port));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const double with = RssMiB(s.pid, "VmRSS:");
  json probe = Probe(s.port, 1.5);  // within the 2 s timeout: the idle ones are still open
  int connected = 0;
  for (int fd : fds) {
    if (fd >= 0) ++connected;
    if (fd >= 0) ::close(fd);
  }
  probe["idle_connections"] = connected;
  probe["rss_delta_mib"] = with - before;
  return probe;
}

json Flood(const Child& s) {
  const double before = RssMiB(s.pid, "VmHWM:");
  const int fd = Connect(s.port);
  const auto t0 = Clock::now();
  SendAll(fd, "POST /healthz HTTP/1.1\r\nHost: bench\r\nTransfer-Encoding: chunked\r\n\r\n");
  const std::string chunk = "100000\r\n" + std::string(1 << 20, 'x') + "\r\n";
  int sent_mib = 0;
  for (; sent_mib < 64; ++sent_mib) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, 2000) <= 0 || !SendAll(fd, chunk)) break;
  }
  if (sent_mib == 64) SendAll(fd, "0\r\n\r\n");
  const int status = ReadResponse(fd, std::chrono::milliseconds(3000));
  ::close(fd);
  return {{"status", status},
          {"sent_mib", sent_mib},
          {"seconds", Ms(Clock::now() - t0) / 1000.0},
          {"peak_rss_growth_mib", RssMiB(s.pid, "VmHWM:") - before}};
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 3;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--seconds") seconds = std::atof(argv[i + 1]);
  ::signal(SIGPIPE, SIG_IGN);
  json out;
  for (const bool beast : {true, false}) {
    const Child s = Spawn(beast);
    json r;
    r["throughput"] = Throughput(s.port, seconds);
    r["trickle"] = Trickle(s);
    r["idle"] = Idle(s);
    r["flood"] = Flood(s);
    ::kill(s.pid, SIGKILL);
    ::waitpid(s.pid, nullptr, 0);
    out[beast ? "beast" : "microhttpd"] = r;
  }
  out["ratio_throughput_beast_over_mhd"] =
      out["beast"]["throughput"]["requests_per_s"].get<double>() /
      std::max(1.0, out["microhttpd"]["throughput"]["requests_per_s"].get<double>());
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
