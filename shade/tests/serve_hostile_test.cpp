// `ooc-shade serve` against hostile clients: a chunked body flood, a header flood, hundreds of
// idle and trickling connections with a /healthz probe and its latency bound, connection caps,
// an archive swapped for a symlink while its job waits, and a FIFO as the graph file. Each case
// fails if the daemon reads without limit, stalls, or opens a path it checked earlier.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/error.h"
#include "ooc/format/manifest.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/serve.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// root/cb.ooc: the Cornell box at 32x32 with 500 VPLs, prepped once per test process.
struct Scratch {
  fs::path dir, root;
  std::string graph_file;  // the name cb.ooc's main view gives its graph file
  Scratch() {
    std::string t = (fs::temp_directory_path() / "ooc-serve-hostile-XXXXXX").string();
    OOC_CHECK(::mkdtemp(t.data()) != nullptr);
    dir = t;
    root = dir / "root";
    fs::create_directories(root);
    const std::string cmd = std::string("\"") + OOC_PREP_EXE + "\" build \"" + OOC_SOURCE_DIR +
                            "/examples/cornell-box/scene.obj\" -o \"" + (root / "cb.ooc").string() +
                            "\" --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller "
                            "--resolution 32x32 --vpls 500 --bounces 1 > \"" +
                            (dir / "prep.log").string() + "\" 2>&1";
    OOC_CHECK(std::system(cmd.c_str()) == 0);
    graph_file = FindManifestView(ReadManifest(ArchiveReader::Open(root / "cb.ooc")), "main")->graph_file;
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

Scratch& S() {
  static Scratch s;
  return s;
}

// The resident set of this process (the daemon runs in it), in MiB.
double RssMiB() {
  std::ifstream f("/proc/self/statm");
  long pages = 0, resident = 0;
  f >> pages >> resident;
  return double(resident) * double(::sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

// A TCP connection to the daemon from `source` (any 127.x.y.z: per-client caps are by address).
int Connect(int port, const char* source = "127.0.0.1") {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  OOC_CHECK(fd >= 0);
  sockaddr_in from{};
  from.sin_family = AF_INET;
  ::inet_pton(AF_INET, source, &from.sin_addr);
  OOC_CHECK(::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) == 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(std::uint16_t(port));
  ::inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  OOC_CHECK(::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) == 0);
  return fd;
}

// Sends until done or the daemon stops taking bytes; returns the bytes it took.
std::size_t SendAll(int fd, const std::string& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, 2000) <= 0 || (p.revents & (POLLERR | POLLHUP))) break;
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
    if (n <= 0) break;
    sent += std::size_t(n);
  }
  return sent;
}

// What the daemon answered on fd before closing it: "" when it closed without an answer.
std::string ReadAnswer(int fd, std::chrono::milliseconds limit = 3000ms) {
  std::string got;
  char buf[4096];
  const auto end = Clock::now() + limit;
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, std::size_t(n));
  }
  return got;
}

// True when the daemon closed fd (EOF or reset) within `limit`.
bool ClosedWithin(int fd, std::chrono::milliseconds limit) {
  const auto end = Clock::now() + limit;
  char buf[4096];
  while (Clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN)) return true;
  }
  return false;
}

ServeOptions Options() {
  ServeOptions o;
  o.root = S().root;
  o.listen = "127.0.0.1:0";
  o.runner = [](const RenderOptions&) { return json{{"fake", true}}; };
  return o;
}

// Sends `head` then `flood` bytes of `unit`; expects `status` (or a close before the flood is in)
// with the daemon's memory barely moved.
void ExpectFloodRefused(int port, const std::string& head, const std::string& unit, std::size_t flood,
                        const std::string& status) {
  const double before = RssMiB();
  const int fd = Connect(port);
  std::size_t sent = SendAll(fd, head);
  for (std::size_t total = 0; total < flood && sent > 0; total += unit.size()) {
    const std::size_t n = SendAll(fd, unit);
    if (n < unit.size()) break;
  }
  const std::string answer = ReadAnswer(fd, 1000ms);
  ::close(fd);
  if (!answer.empty()) {
    EXPECT_EQ(answer.substr(0, 12), "HTTP/1.1 " + status) << answer.substr(0, 200);
  }
  EXPECT_LT(RssMiB() - before, 32.0) << "the daemon buffered the flood";
}

TEST(ServeHostile, ChunkedAndHeaderFloodsAreRefusedAsTheyArrive) {
  Server server(Options());
  server.Start();
  const std::string mib_chunk = "100000\r\n" + std::string(1 << 20, 'x') + "\r\n";
  // 128 MiB chunked to a route that takes no body, with no token: refused at 64 KiB.
  ExpectFloodRefused(server.port(), "POST /healthz HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n",
                     mib_chunk, 128u << 20, "413");
  ExpectFloodRefused(server.port(),
                     "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                     "Transfer-Encoding: chunked\r\n\r\n",
                     mib_chunk, 256u << 20, "413");
  // A Content-Length over the limit is refused on the headers alone.
  {
    const int fd = Connect(server.port());
    SendAll(fd, "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 268435456\r\n\r\n");
    EXPECT_EQ(ReadAnswer(fd, 2000ms).substr(0, 12), "HTTP/1.1 413");
    ::close(fd);
  }
  // 100 MB of headers: 431 at 16 KiB.
  ExpectFloodRefused(server.port(), "GET /healthz HTTP/1.1\r\nHost: x\r\n",
                     "X-Flood: " + std::string(1000, 'a') + "\r\n", 100u << 20, "431");
  httplib::Client c("127.0.0.1", server.port());
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

TEST(ServeHostile, HealthzAnswersFastWhileHundredsOfIdleAndTricklingClientsHang) {
  ServeOptions o = Options();
  o.limits.request_timeout = 3000ms;
  Server server(o);
  server.Start();
  std::vector<int> idle, trickle;
  for (int i = 0; i < 200; ++i) idle.push_back(Connect(server.port(), "127.0.0.2"));
  for (int i = 0; i < 200; ++i) trickle.push_back(Connect(server.port(), "127.0.0.3"));
  const std::string request = "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ";
  httplib::Client c("127.0.0.1", server.port());
  c.set_read_timeout(5, 0);
  double worst_ms = 0;
  for (std::size_t step = 0; step < 12; ++step) {  // ~1.2 s: one byte per trickler per step
    for (int fd : trickle) SendAll(fd, std::string(1, request[std::min(step, request.size() - 1)]));
    const auto t0 = Clock::now();
    const auto r = c.Get("/healthz");
    worst_ms = std::max(worst_ms, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    EXPECT_EQ(r->status, 200);
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_LT(worst_ms, 100.0) << "/healthz took " << worst_ms << " ms under 400 hanging connections";
  // The request deadline is not extended by activity: the tricklers are cut off with the idle ones.
  EXPECT_TRUE(ClosedWithin(trickle.front(), 4000ms)) << "a trickling client outlived --request-timeout";
  EXPECT_TRUE(ClosedWithin(idle.front(), 1000ms)) << "an idle client outlived --request-timeout";
  for (int fd : idle) ::close(fd);
  for (int fd : trickle) ::close(fd);
}

TEST(ServeHostile, ConnectionCapsAnswer429PerClientAnd503InAll) {
  ServeOptions o = Options();
  o.limits.max_connections = 6;
  o.limits.max_connections_per_client = 3;
  Server server(o);
  server.Start();
  std::vector<int> held;
  for (int i = 0; i < 3; ++i) held.push_back(Connect(server.port(), "127.0.0.2"));
  std::this_thread::sleep_for(100ms);  // accepted and counted
  int fd = Connect(server.port(), "127.0.0.2");
  EXPECT_EQ(ReadAnswer(fd).substr(0, 12), "HTTP/1.1 429");
  ::close(fd);
  for (int i = 0; i < 3; ++i) held.push_back(Connect(server.port(), "127.0.0.3"));
  std::this_thread::sleep_for(100ms);
  fd = Connect(server.port(), "127.0.0.4");
  EXPECT_EQ(ReadAnswer(fd).substr(0, 12), "HTTP/1.1 503");
  ::close(fd);
  for (int h : held) ::close(h);
  std::this_thread::sleep_for(100ms);  // released
  httplib::Client c("127.0.0.1", server.port());
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// A runner that renders for real once `gate` opens, so the job reads its files late.
JobRunner GatedRender(std::shared_ptr<std::atomic<bool>> gate) {
  return [gate](const RenderOptions& o) {
    while (!gate->load()) std::this_thread::sleep_for(5ms);
    return Render(o);
  };
}

json WaitFinished(httplib::Client& c, const std::string& id) {
  json s;
  for (const auto end = Clock::now() + 60s; Clock::now() < end; std::this_thread::sleep_for(20ms)) {
    const auto r = c.Get("/v1/jobs/" + id);
    if (!r) continue;
    s = json::parse(r->body, nullptr, false);
    const std::string state = s.value("state", std::string());
    if (state == "done" || state == "failed" || state == "cancelled") return s;
  }
  ADD_FAILURE() << "job " << id << " did not finish: " << s.dump();
  return s;
}

TEST(ServeHostile, ArchiveAndGraphSwappedForSymlinksAfterPostAreNotRead) {
  const fs::path sub = S().root / "swap";
  fs::create_directories(sub);
  fs::copy_file(S().root / "cb.ooc", sub / "swap.ooc", fs::copy_options::overwrite_existing);
  fs::copy_file(S().root / S().graph_file, sub / S().graph_file, fs::copy_options::overwrite_existing);
  std::ofstream(S().dir / "outside.ooc") << "not the archive that was posted";
  auto gate = std::make_shared<std::atomic<bool>>(false);
  ServeOptions o = Options();
  o.runner = GatedRender(gate);
  Server server(o);
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  const auto r = c.Post("/v1/jobs", json{{"archive", "swap/swap.ooc"}}.dump(), "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const std::string id = json::parse(r->body)["id"];
  // While it waits: both files become symlinks out of the root.
  fs::remove(sub / "swap.ooc");
  fs::create_symlink(S().dir / "outside.ooc", sub / "swap.ooc");
  fs::remove(sub / S().graph_file);
  fs::create_symlink(S().dir / "outside.ooc", sub / S().graph_file);
  gate->store(true);
  const json s = WaitFinished(c, id);
  EXPECT_EQ(s.value("state", std::string()), "done") << "the job read the swapped path: " << s.dump();
  // And a new job on the swapped path is refused.
  const auto again = c.Post("/v1/jobs", json{{"archive", "swap/swap.ooc"}}.dump(), "application/json");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 403) << again->body;
}

TEST(ServeHostile, FifoGraphFileFailsTheJobAsBadInputWithoutHanging) {
  const fs::path sub = S().root / "fifo";
  fs::create_directories(sub);
  fs::copy_file(S().root / "cb.ooc", sub / "cb.ooc", fs::copy_options::overwrite_existing);
  ASSERT_EQ(::mkfifo((sub / S().graph_file).c_str(), 0600), 0);
  ServeOptions o = Options();
  o.runner = GatedRender(std::make_shared<std::atomic<bool>>(true));
  Server server(o);
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  const auto t0 = Clock::now();
  const auto r = c.Post("/v1/jobs", json{{"archive", "fifo/cb.ooc"}}.dump(), "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const json s = WaitFinished(c, json::parse(r->body)["id"]);
  EXPECT_LT(Clock::now() - t0, 10s);
  EXPECT_EQ(s.value("state", std::string()), "failed") << s.dump();
  EXPECT_EQ(s["error"].value("code", std::string()), "bad_input") << s.dump();
  EXPECT_NE(s["error"].value("message", std::string()).find(S().graph_file), std::string::npos) << s.dump();
  const auto image = c.Get("/v1/jobs/" + s.value("id", std::string()) + "/image");
  ASSERT_TRUE(image);
  EXPECT_EQ(image->status, 422);
}

}  // namespace
}  // namespace ooc::shade
