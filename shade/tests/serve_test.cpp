// `ooc-shade serve` on loopback: the happy path, 20 concurrent clients, bad requests, tokens,
// queue bounds, cancel, a corrupt archive, TTL, a client hanging up mid-download, and
// SIGTERM against the daemon as a child process. The archive is the Cornell box prepped at
// 32x32 with 500 VPLs by the real ooc-prep, once per test process.
#include "ooc/shade/service/serve.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/output/image_metrics.h"
#include "ooc/shade/output/image_output.h"
#include "ooc/shade/render/merge.h"
#include "ooc/shade/render/render.h"
#include "ooc/shade/service/json_schema.h"

namespace ooc::shade {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

// One scratch folder per test process, with root/cb.ooc prepped and (lazily) the one-shot render.
struct Scratch {
  fs::path dir, root, archive;
  Scratch() {
    std::string t = (fs::temp_directory_path() / "ooc-serve-test-XXXXXX").string();
    OOC_CHECK(::mkdtemp(t.data()) != nullptr);
    dir = t;
    root = dir / "root";
    fs::create_directories(root);
    archive = root / "cb.ooc";
    Prep(archive, "--resolution 32x32 --vpls 500 --bounces 1");
  }
  // A slower archive (64x64, 5000 VPLs; ~300 scheduled vertices with --exact) for SIGTERM mid-job.
  const fs::path& Big() {
    static std::once_flag once;
    std::call_once(once, [&] { Prep(root / "big.ooc", "--resolution 64x64 --vpls 5000 --bounces 1"); });
    static const fs::path big = root / "big.ooc";
    return big;
  }
  void Prep(const fs::path& out, const std::string& settings) const {
    const std::string cmd = std::string("\"") + OOC_PREP_EXE + "\" build \"" + OOC_SOURCE_DIR +
                            "/examples/cornell-box/scene.obj\" -o \"" + out.string() +
                            "\" --eye 0,0,3.9 --target 0,0,2.9 --up 0,1,0 --fov 39.3077 --fov-axis smaller " +
                            settings + " > \"" + (dir / "prep.log").string() + "\" 2>&1";
    OOC_CHECK(std::system(cmd.c_str()) == 0);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  // The one-shot `render` of the same job, for image equality.
  const ExrImage& Reference() {
    static std::once_flag once;
    static ExrImage image;
    std::call_once(once, [&] {
      RenderOptions o;
      o.archive = archive;
      o.output = dir / "reference.exr";
      Render(o);
      image = ReadExr(o.output.string());
    });
    return image;
  }
};

Scratch& S() {
  static Scratch s;
  return s;
}

// A runner that writes `bytes` of fake image without a device, and waits on `gate` if set.
struct FakeRunner {
  std::size_t bytes = 16;
  std::shared_ptr<std::atomic<bool>> gate = std::make_shared<std::atomic<bool>>(true);
  JobRunner Runner() const {
    return [bytes = bytes, gate = gate](const RenderOptions& o) {
      while (!gate->load()) {
        if (o.cancelled && o.cancelled()) throw RenderCancelled();
        std::this_thread::sleep_for(5ms);
      }
      std::ofstream f(o.output, std::ios::binary);
      std::string chunk(1 << 20, 'x');
      for (std::size_t left = bytes; left > 0;) {
        const std::size_t n = std::min(left, chunk.size());
        f.write(chunk.data(), std::streamsize(n));
        left -= n;
      }
      return json{{"fake", true}};
    };
  }
};

ServeOptions Options() {
  ServeOptions o;
  o.root = S().root;
  o.listen = "127.0.0.1:0";
  return o;
}

httplib::Client Client(const Server& server) {
  httplib::Client c("127.0.0.1", server.port());
  c.set_connection_timeout(5, 0);
  c.set_read_timeout(30, 0);
  return c;
}

json Body(const httplib::Result& r) {
  EXPECT_TRUE(r);
  if (!r) return json();
  return json::parse(r->body, nullptr, false);
}

// Checks an error answer: the status, the code, the schema, and that no host path leaks.
void ExpectError(const httplib::Result& r, int status, const std::string& code) {
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, status) << r->body;
  const json j = json::parse(r->body, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << r->body;
  const auto v = JsonSchema::Builtin("error").Validate(j);
  EXPECT_FALSE(v) << v->pointer << " " << v->message << " in " << r->body;
  EXPECT_EQ(j["error"]["code"], code) << r->body;
  EXPECT_EQ(r->body.find(S().dir.string()), std::string::npos) << "leaks a host path: " << r->body;
}

std::string Submit(httplib::Client& c, const json& job) {
  const auto r = c.Post("/v1/jobs", job.dump(), "application/json");
  EXPECT_TRUE(r);
  if (!r) return "";
  EXPECT_EQ(r->status, 202) << r->body;
  return json::parse(r->body, nullptr, false).value("id", std::string());
}

json WaitFinished(httplib::Client& c, const std::string& id, std::chrono::seconds limit = 120s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  json s;
  while (std::chrono::steady_clock::now() < end) {
    s = Body(c.Get("/v1/jobs/" + id));
    const std::string state = s.value("state", std::string());
    if (state == "done" || state == "failed" || state == "cancelled") return s;
    std::this_thread::sleep_for(20ms);
  }
  ADD_FAILURE() << "job " << id << " did not finish: " << s.dump();
  return s;
}

void ExpectHealthy(httplib::Client& c) {
  const auto r = c.Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body, nullptr, false).value("status", std::string()), "ok");
}

ExrImage ReadBodyAsExr(const std::string& body, const fs::path& file) {
  std::ofstream(file, std::ios::binary).write(body.data(), std::streamsize(body.size()));
  return ReadExr(file.string());
}

TEST(ServePieces, ResolveArchiveKeepsJobsUnderTheRoot) {
  const fs::path root = fs::canonical(S().root);
  EXPECT_EQ(ResolveArchive(root, "cb.ooc").status, 0);
  EXPECT_EQ(ResolveArchive(root, "cb.ooc").path, root / "cb.ooc");
  EXPECT_EQ(ResolveArchive(root, "./cb.ooc").status, 0);
  EXPECT_EQ(ResolveArchive(root, "/etc/passwd").status, 400);
  EXPECT_EQ(ResolveArchive(root, "../root/cb.ooc").status, 400);
  EXPECT_EQ(ResolveArchive(root, "a/../../x").status, 400);
  EXPECT_EQ(ResolveArchive(root, "").status, 400);
  EXPECT_EQ(ResolveArchive(root, std::string("cb\0.ooc", 7)).status, 400);
  EXPECT_EQ(ResolveArchive(root, "missing.ooc").status, 404);
  fs::create_directories(S().dir / "outside");
  std::ofstream(S().dir / "outside" / "x.ooc") << "x";
  std::error_code ec;
  fs::create_directory_symlink(S().dir / "outside", root / "link", ec);
  EXPECT_EQ(ResolveArchive(root, "link/x.ooc").status, 403);
  EXPECT_EQ(ResolveArchive(root, "link/x.ooc").message.find(S().dir.string()), std::string::npos);
  // A sibling whose name starts with the root's is not under it.
  fs::create_directories(root.string() + "2");
  std::ofstream(root.string() + "2/y.ooc") << "y";
  fs::create_symlink(root.string() + "2/y.ooc", root / "y.ooc", ec);
  EXPECT_EQ(ResolveArchive(root, "y.ooc").status, 403);
}

TEST(ServePieces, TokensLoopbackAndScrubbing) {
  EXPECT_TRUE(ConstantTimeEquals("secret", "secret"));
  EXPECT_FALSE(ConstantTimeEquals("secret", "secreT"));
  EXPECT_FALSE(ConstantTimeEquals("secret", "secret2"));
  EXPECT_FALSE(ConstantTimeEquals("", "x"));
  EXPECT_TRUE(IsLoopbackHost("127.0.0.1"));
  EXPECT_TRUE(IsLoopbackHost("127.1.2.3"));
  EXPECT_TRUE(IsLoopbackHost("::1"));
  EXPECT_TRUE(IsLoopbackHost("localhost"));
  EXPECT_FALSE(IsLoopbackHost("0.0.0.0"));
  EXPECT_FALSE(IsLoopbackHost("127.0.0.1.evil.com"));
  EXPECT_FALSE(IsLoopbackHost("10.0.0.1"));
  EXPECT_EQ(ScrubPaths("/srv/root/a/cb.ooc: chunk 3 at byte offset 12", "/srv/root", "/tmp/w"),
            "a/cb.ooc: chunk 3 at byte offset 12");
  EXPECT_EQ(ScrubPaths("cannot open '/etc/shadow' or /tmp/w/1/image.exr", "/srv/root", "/tmp/w"),
            "cannot open '<path>' or <job>/1/image.exr");
  EXPECT_EQ(StatusForJobError("bad_input"), 422);
  EXPECT_EQ(StatusForJobError("resource_limit"), 507);
}

TEST(Serve, HappyPathMatchesTheOneShotRender) {
  const ExrImage& ref = S().Reference();
  Server server(Options());
  server.Start();
  auto c = Client(server);
  ExpectHealthy(c);
  const std::string id = Submit(c, {{"archive", "cb.ooc"}, {"view", "main"}, {"strategy", "naive1"}});
  ASSERT_EQ(id.size(), 32u);
  const json status = WaitFinished(c, id);
  EXPECT_EQ(status["state"], "done") << status.dump();
  EXPECT_EQ(status["progress"], 1.0);
  EXPECT_FALSE(JsonSchema::Builtin("job_status").Validate(status)) << status.dump();

  const auto image = c.Get("/v1/jobs/" + id + "/image");
  ASSERT_TRUE(image);
  ASSERT_EQ(image->status, 200);
  EXPECT_EQ(image->get_header_value("Content-Type"), "image/x-exr");
  const ExrImage got = ReadBodyAsExr(image->body, S().dir / "happy.exr");
  ASSERT_EQ(got.width, ref.width);
  ASSERT_EQ(got.height, ref.height);
  EXPECT_EQ(got.rgb, ref.rgb);

  // The stats a real render emits validate against schemas/stats.json.
  const json stats = Body(c.Get("/v1/jobs/" + id + "/stats"));
  const auto v = JsonSchema::Builtin("stats").Validate(stats);
  EXPECT_FALSE(v) << v->pointer << " " << v->message;
  EXPECT_EQ(stats["strategy"], "naive1");

  const auto del = c.Delete("/v1/jobs/" + id);
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 204);
  ExpectError(c.Get("/v1/jobs/" + id), 404, "not_found");
  ExpectHealthy(c);
}

// Two jobs with "shard": their images are partial ones that merge into the one-shot image.
TEST(Serve, ShardJobsMergeIntoTheOneShotImage) {
  const ExrImage& ref = S().Reference();
  Server server(Options());
  server.Start();
  auto c = Client(server);
  MergeOptions merge;
  for (const char* shard : {"1/2", "2/2"}) {
    const std::string id = Submit(c, {{"archive", "cb.ooc"}, {"shard", shard}});
    const json status = WaitFinished(c, id);
    ASSERT_EQ(status["state"], "done") << status.dump();
    const json stats = Body(c.Get("/v1/jobs/" + id + "/stats"));
    EXPECT_EQ(stats["shard"]["index"], shard[0] - '0');
    const auto image = c.Get("/v1/jobs/" + id + "/image");
    ASSERT_TRUE(image);
    ASSERT_EQ(image->status, 200);
    merge.parts.push_back(S().dir / (std::string("shard-") + shard[0] + ".exr"));
    const ExrImage part = ReadBodyAsExr(image->body, merge.parts.back());
    EXPECT_NE(part.rgb, ref.rgb) << "shard " << shard << " is the whole frame";
  }
  merge.output = S().dir / "merged.exr";
  MergeShards(merge);
  const ExrImage merged = ReadExr(merge.output.string());
  ASSERT_EQ(merged.rgb.size(), ref.rgb.size());
  EXPECT_LE(CompareImages(merged.rgb, ref.rgb).relmse, 1e-6);
  ExpectError(c.Post("/v1/jobs", json({{"archive", "cb.ooc"}, {"shard", "3/2"}}).dump(), "application/json"),
              400, "invalid_job");
}

TEST(Serve, TwentyConcurrentClientsAllGetTheOneShotImage) {
  const ExrImage& ref = S().Reference();
  ServeOptions o = Options();
  o.max_queue = 32;
  Server server(o);
  server.Start();
  constexpr int kClients = 20;
  std::vector<std::thread> clients;
  std::vector<std::string> failures(kClients);
  std::atomic<int> done{0};
  for (int i = 0; i < kClients; ++i)
    clients.emplace_back([&, i] {
      httplib::Client c("127.0.0.1", server.port());
      c.set_read_timeout(60, 0);
      const auto r = c.Post("/v1/jobs", json{{"archive", "cb.ooc"}}.dump(), "application/json");
      if (!r || r->status != 202)
        return void(failures[i] = "submit failed: " + (r ? std::to_string(r->status) + " " + r->body
                                                         : httplib::to_string(r.error())));
      const std::string id = json::parse(r->body)["id"];
      for (auto end = std::chrono::steady_clock::now() + 300s; std::chrono::steady_clock::now() < end;) {
        const auto s = c.Get("/v1/jobs/" + id);
        if (!s || s->status != 200) return void(failures[i] = "status failed");
        const std::string state = json::parse(s->body)["state"];
        if (state == "done") break;
        if (state != "queued" && state != "running") return void(failures[i] = "state " + state);
        std::this_thread::sleep_for(50ms);
      }
      const auto img = c.Get("/v1/jobs/" + id + "/image");
      if (!img || img->status != 200) return void(failures[i] = "image failed");
      const ExrImage got = ReadBodyAsExr(img->body, S().dir / ("c" + std::to_string(i) + ".exr"));
      if (got.rgb != ref.rgb) return void(failures[i] = "image differs from the one-shot render");
      ++done;
    });
  for (auto& t : clients) t.join();
  for (int i = 0; i < kClients; ++i) EXPECT_EQ(failures[i], "") << "client " << i;
  EXPECT_EQ(done.load(), kClients);
}

TEST(Serve, BadRequestsGetTheRight4xxAndTheDaemonStaysHealthy) {
  ServeOptions o = Options();
  o.runner = FakeRunner().Runner();
  Server server(o);
  server.Start();
  auto c = Client(server);
  ExpectError(c.Post("/v1/jobs", "{\"archive\": ", "application/json"), 400, "bad_json");
  ExpectError(c.Post("/v1/jobs", "[1, 2", "application/json"), 400, "bad_json");
  // Trailing bytes are refused, after a NUL too (nlohmann's lexer stops at a NUL).
  const std::string job = R"({"archive": "cb.ooc"})";
  ExpectError(c.Post("/v1/jobs", job + " x", "application/json"), 400, "bad_json");
  ExpectError(c.Post("/v1/jobs", job + std::string(1, '\0') + "garbage", "application/json"), 400,
              "bad_json");

  // Schema violations name the JSON pointer of the bad member.
  struct Case {
    json job;
    std::string pointer;
  };
  const Case cases[] = {
      {{{"archive", "cb.ooc"}, {"error", 2}}, "/error"},
      {{{"archive", "cb.ooc"}, {"error", 0}}, "/error"},
      {{{"archive", "cb.ooc"}, {"strategy", "fastest"}}, "/strategy"},
      {{{"archive", "cb.ooc"}, {"colour", "red"}}, "/colour"},
      {{{"archive", "cb.ooc"}, {"device_budget", "lots"}}, "/device_budget"},
      {{{"archive", "cb.ooc"}, {"device_budget", -5}}, "/device_budget"},
      {{{"archive", "cb.ooc"}, {"exact", "yes"}}, "/exact"},
      {{{"view", "main"}}, "/archive"},
      {json::array({1}), ""},
  };
  for (const Case& k : cases) {
    const auto r = c.Post("/v1/jobs", k.job.dump(), "application/json");
    ExpectError(r, 400, "invalid_job");
    if (r) {
      EXPECT_EQ(json::parse(r->body)["error"].value("pointer", std::string("?")), k.pointer) << k.job.dump();
    }
  }

  // Paths: absolute and '..' are 400, an escaping symlink 403, a missing archive 404.
  ExpectError(c.Post("/v1/jobs", json{{"archive", "/etc/passwd"}}.dump(), "application/json"), 400,
              "invalid_job");
  ExpectError(c.Post("/v1/jobs", json{{"archive", "../cb.ooc"}}.dump(), "application/json"), 400, "bad_path");
  ExpectError(c.Post("/v1/jobs", json{{"archive", "x/../../../etc/passwd"}}.dump(), "application/json"), 400,
              "bad_path");
  fs::create_directories(S().dir / "secret");
  std::ofstream(S().dir / "secret" / "s.ooc") << "s";
  std::error_code ec;
  fs::create_directory_symlink(S().dir / "secret", S().root / "escape", ec);
  ExpectError(c.Post("/v1/jobs", json{{"archive", "escape/s.ooc"}}.dump(), "application/json"), 403,
              "forbidden_path");
  ExpectError(c.Post("/v1/jobs", json{{"archive", "nope.ooc"}}.dump(), "application/json"), 404,
              "archive_not_found");

  // An oversized body is 413 (the limit is 64 KiB).
  const std::string big = json{{"archive", std::string(200 * 1024, 'a')}}.dump();
  ExpectError(c.Post("/v1/jobs", big, "application/json"), 413, "payload_too_large");
  ExpectError(c.Get("/v1/jobs/0123456789abcdef0123456789abcdef"), 404, "not_found");
  ExpectError(c.Get("/v1/nothing"), 404, "not_found");
  ExpectHealthy(c);
  // And it still takes a good job.
  const std::string id = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(WaitFinished(c, id)["state"], "done");
  ExpectHealthy(c);
}

TEST(Serve, TokenProtectedServerRefusesMissingOrWrongTokens) {
  const fs::path token = S().dir / "token";
  std::ofstream(token) << "s3cret-token\n";
  ServeOptions o = Options();
  o.token_file = token;
  o.runner = FakeRunner().Runner();
  Server server(o);
  server.Start();
  auto c = Client(server);
  ExpectError(c.Post("/v1/jobs", json{{"archive", "cb.ooc"}}.dump(), "application/json"), 401,
              "unauthorized");
  ExpectError(c.Get("/v1/jobs/0123456789abcdef0123456789abcdef"), 401, "unauthorized");
  {
    auto bad = Client(server);
    bad.set_bearer_token_auth("s3cret-tokem");
    const auto r = bad.Post("/v1/jobs", json{{"archive", "cb.ooc"}}.dump(), "application/json");
    ExpectError(r, 401, "unauthorized");
    if (r) {
      EXPECT_EQ(r->get_header_value("WWW-Authenticate").rfind("Bearer", 0), 0u);
    }
  }
  ExpectHealthy(c);  // /healthz needs no token
  c.set_bearer_token_auth("s3cret-token");
  const std::string id = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(WaitFinished(c, id)["state"], "done");

  // Beyond loopback a token is required.
  ServeOptions open = Options();
  open.listen = "0.0.0.0:0";
  try {
    Server s(open);
    FAIL() << "a non-loopback --listen without --token-file was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadArguments);
  }
}

TEST(Serve, FullQueueAnswers429WithRetryAfter) {
  FakeRunner fake;
  fake.gate->store(false);
  ServeOptions o = Options();
  o.max_queue = 2;
  o.runner = fake.Runner();
  Server server(o);
  server.Start();
  auto c = Client(server);
  const std::string first = Submit(c, {{"archive", "cb.ooc"}});
  for (auto end = std::chrono::steady_clock::now() + 10s;
       Body(c.Get("/v1/jobs/" + first))["state"] != "running" && std::chrono::steady_clock::now() < end;)
    std::this_thread::sleep_for(5ms);
  Submit(c, {{"archive", "cb.ooc"}});
  const std::string third = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(Body(c.Get("/v1/jobs/" + third))["queue_position"], 2);
  const auto r = c.Post("/v1/jobs", json{{"archive", "cb.ooc"}}.dump(), "application/json");
  ExpectError(r, 429, "queue_full");
  if (r) {
    EXPECT_GE(std::atoi(r->get_header_value("Retry-After").c_str()), 1);
  }
  // Cancelling a queued job makes room.
  EXPECT_EQ(Body(c.Delete("/v1/jobs/" + third))["state"], "cancelled");
  Submit(c, {{"archive", "cb.ooc"}});
  fake.gate->store(true);
  EXPECT_EQ(WaitFinished(c, first)["state"], "done");
  ExpectHealthy(c);
}

TEST(Serve, CancelStopsARunningRenderWithinASecond) {
  // The real render, slowed to 100 ms per scheduled vertex so a cancel lands mid-job.
  ServeOptions o = Options();
  std::atomic<int> vertices_after_cancel{0};
  std::atomic<bool> cancel_seen{false};
  o.runner = [&](const RenderOptions& ro) {
    RenderOptions r = ro;
    r.progress = [&, p = ro.progress](double f) {
      p(f);
      if (cancel_seen) ++vertices_after_cancel;
      std::this_thread::sleep_for(100ms);
    };
    r.cancelled = [&, c = ro.cancelled] { return cancel_seen = c(); };
    return Render(r);
  };
  Server server(o);
  server.Start();
  auto c = Client(server);
  const std::string id = Submit(c, {{"archive", "cb.ooc"}});
  for (auto end = std::chrono::steady_clock::now() + 60s; std::chrono::steady_clock::now() < end;) {
    const json s = Body(c.Get("/v1/jobs/" + id));
    if (s["state"] == "running" && s["progress"].get<double>() > 0) break;
    std::this_thread::sleep_for(10ms);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const json answer = Body(c.Delete("/v1/jobs/" + id));
  EXPECT_EQ(answer["id"], id);
  const json s = WaitFinished(c, id, 5s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(s["state"], "cancelled") << s.dump();
  EXPECT_LT(s["progress"].get<double>(), 1.0);
  EXPECT_LT(took, 1.0);
  EXPECT_LE(vertices_after_cancel.load(), 1);
  ExpectError(c.Get("/v1/jobs/" + id + "/image"), 409, "cancelled");
  // The device was released: the next job renders normally.
  const std::string next = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(WaitFinished(c, next)["state"], "done");
}

TEST(Serve, CorruptOrTruncatedArchiveFailsThatJobOnly) {
  std::string bytes;
  {
    std::ifstream f(S().archive, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), {});
  }
  std::ofstream(S().root / "truncated.ooc", std::ios::binary)
      .write(bytes.data(), std::streamsize(bytes.size() / 2));
  std::string flipped = bytes;
  for (std::size_t at = 4096; at < flipped.size(); at += 997) flipped[at] ^= 0x5A;  // index included
  std::ofstream(S().root / "flipped.ooc", std::ios::binary)
      .write(flipped.data(), std::streamsize(flipped.size()));
  // Payload bytes only (the index sits at the end): found when a block is read, mid-render.
  std::string payload = bytes;
  for (std::size_t at = 4096; at < payload.size() / 2; at += 997) payload[at] ^= 0x5A;
  std::ofstream(S().root / "payload.ooc", std::ios::binary)
      .write(payload.data(), std::streamsize(payload.size()));
  std::ofstream(S().root / "garbage.ooc") << "not an archive at all";

  Server server(Options());
  server.Start();
  auto c = Client(server);
  for (const char* name : {"truncated.ooc", "flipped.ooc", "payload.ooc", "garbage.ooc"}) {
    const std::string id = Submit(c, {{"archive", name}});
    const json s = WaitFinished(c, id);
    EXPECT_EQ(s["state"], "failed") << name << ": " << s.dump();
    EXPECT_FALSE(JsonSchema::Builtin("job_status").Validate(s)) << s.dump();
    ASSERT_TRUE(s.contains("error")) << s.dump();
    EXPECT_EQ(s["error"].value("code", std::string()), "bad_input") << s.dump();
    EXPECT_EQ(s.dump().find(S().dir.string()), std::string::npos) << "leaks a host path: " << s.dump();
    ExpectError(c.Get("/v1/jobs/" + id + "/image"), 422, "bad_input");
    ExpectHealthy(c);
  }
  // A view the archive lacks is the client's mistake.
  const std::string noview = Submit(c, {{"archive", "cb.ooc"}, {"view", "side"}});
  EXPECT_EQ(WaitFinished(c, noview)["error"].value("code", std::string()), "bad_request");
  const std::string good = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(WaitFinished(c, good)["state"], "done");
}

TEST(Serve, ResultsExpireAfterTheTtl) {
  ServeOptions o = Options();
  o.runner = FakeRunner().Runner();
  o.result_ttl = 1s;
  Server server(o);
  server.Start();
  auto c = Client(server);
  const std::string id = Submit(c, {{"archive", "cb.ooc"}});
  EXPECT_EQ(WaitFinished(c, id)["state"], "done");
  const auto image = c.Get("/v1/jobs/" + id + "/image");
  ASSERT_TRUE(image);
  EXPECT_EQ(image->status, 200);
  std::this_thread::sleep_for(2500ms);
  ExpectError(c.Get("/v1/jobs/" + id), 404, "not_found");
}

TEST(Serve, ClientHangingUpMidDownloadHarmsNothing) {
  FakeRunner fake;
  fake.bytes = 64u << 20;  // far more than the socket buffers hold
  ServeOptions o = Options();
  o.runner = fake.Runner();
  Server server(o);
  server.Start();
  auto c = Client(server);
  const std::string id = Submit(c, {{"archive", "cb.ooc"}});
  ASSERT_EQ(WaitFinished(c, id)["state"], "done");
  for (int round = 0; round < 3; ++round) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(std::uint16_t(server.port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    const std::string req = "GET /v1/jobs/" + id + "/image HTTP/1.1\r\nHost: x\r\n\r\n";
    ASSERT_EQ(::send(fd, req.data(), req.size(), 0), ssize_t(req.size()));
    char buf[4096];
    EXPECT_GT(::recv(fd, buf, sizeof buf, 0), 0);
    ::close(fd);  // hang up with most of the body unsent
  }
  ExpectHealthy(c);
  std::size_t received = 0;
  const auto r = c.Get("/v1/jobs/" + id + "/image", [&](const char*, std::size_t n) {
    received += n;
    return true;
  });
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(received, fake.bytes);
}

// The daemon as a child process: SIGTERM mid-job exits 0, finishing or cancelling the job.
struct Child {
  pid_t pid = -1;
  int port = 0;
  fs::path log;
  Child(const std::vector<std::string>& extra, const std::string& tag) {
    const fs::path port_file = S().dir / ("port-" + tag);
    log = S().dir / ("serve-" + tag + ".log");
    std::vector<std::string> args = {OOC_SHADE_EXE, "serve",       "--root",      S().root.string(),
                                     "--listen",    "127.0.0.1:0", "--port-file", port_file.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    pid = ::fork();
    if (pid == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::setenv("XDG_RUNTIME_DIR", "/tmp", 0);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    for (auto end = std::chrono::steady_clock::now() + 20s;
         std::chrono::steady_clock::now() < end && !port;) {
      std::ifstream f(port_file);
      f >> port;
      if (!port) std::this_thread::sleep_for(10ms);
    }
  }
  // Exit status after SIGTERM, or -1 when it does not exit within `limit`.
  int Wait(std::chrono::seconds limit) {
    for (auto end = std::chrono::steady_clock::now() + limit; std::chrono::steady_clock::now() < end;) {
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(10ms);
    }
    return -1;
  }
  std::string Log() const {
    std::ifstream f(log);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  ~Child() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
};

// finish: the small archive's exact render (under a second) runs to the end after the signal;
// cancel: the big archive's exact render (~20 s) stops after its current vertex.
void SigtermMidJob(const std::string& on_term) {
  const bool cancel = on_term == "cancel";
  const std::string archive = cancel ? (S().Big(), "big.ooc") : "cb.ooc";
  Child child({"--on-term", on_term}, on_term);
  ASSERT_GT(child.port, 0) << child.Log();
  httplib::Client c("127.0.0.1", child.port);
  c.set_read_timeout(30, 0);
  const std::string first = Submit(c, {{"archive", archive}, {"exact", true}});
  const std::string second = Submit(c, {{"archive", archive}, {"exact", true}});
  // Mid-job: the render has shaded at least one vertex.
  for (auto end = std::chrono::steady_clock::now() + 60s; std::chrono::steady_clock::now() < end;) {
    const json s = Body(c.Get("/v1/jobs/" + first));
    if (s["state"] != "queued" && (!cancel || s.value("progress", 0.0) > 0)) break;
    std::this_thread::sleep_for(2ms);
  }
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(child.pid, SIGTERM), 0);
  const int rc = child.Wait(60s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(rc, 0) << child.Log();
  const std::string log = child.Log();
  EXPECT_NE(log.find("SIGTERM"), std::string::npos) << log;
  // The queued job never started; the running one finished or was cancelled as asked.
  EXPECT_EQ(log.find("job " + second), std::string::npos) << log;
  EXPECT_NE(log.find("job " + first + " (" + archive + "): " + (cancel ? "cancelled" : "done")),
            std::string::npos)
      << log;
  if (cancel) {
    EXPECT_LT(took, 3.0) << "the cancel took " << took << " s";
  }
  // Nothing listens any more.
  EXPECT_FALSE(c.Get("/healthz"));
}

TEST(ServeProcess, SigtermFinishesTheRunningJobAndExitsZero) { SigtermMidJob("finish"); }
TEST(ServeProcess, SigtermCancelsTheRunningJobAndExitsZero) { SigtermMidJob("cancel"); }

TEST(ServeProcess, SubmitStatusFetchFromTheShell) {
  Child child({}, "cli");
  ASSERT_GT(child.port, 0) << child.Log();
  const std::string server = "http://127.0.0.1:" + std::to_string(child.port);
  const std::string exe = std::string("\"") + OOC_SHADE_EXE + "\"";
  const fs::path id_file = S().dir / "cli-id";
  ASSERT_EQ(
      std::system(
          (exe + " submit --server " + server + " --archive cb.ooc > \"" + id_file.string() + "\"").c_str()),
      0);
  std::string id;
  std::ifstream(id_file) >> id;
  ASSERT_EQ(id.size(), 32u);
  const fs::path out = S().dir / "cli.exr", stats = S().dir / "cli-stats.json";
  ASSERT_EQ(std::system((exe + " fetch " + id + " --server " + server + " -o \"" + out.string() +
                         "\" --stats \"" + stats.string() + "\" --wait")
                            .c_str()),
            0);
  EXPECT_EQ(ReadExr(out.string()).rgb, S().Reference().rgb);
  std::ifstream sf(stats);
  EXPECT_FALSE(JsonSchema::Builtin("stats").Validate(json::parse(sf)));
  // An unknown job is a bad argument (exit 1); a bad archive path too.
  EXPECT_EQ(
      WEXITSTATUS(std::system(
          (exe + " status 0123456789abcdef0123456789abcdef --server " + server + " 2>/dev/null").c_str())),
      1);
  EXPECT_EQ(WEXITSTATUS(std::system(
                (exe + " submit --server " + server + " --archive ../x.ooc 2>/dev/null").c_str())),
            1);
  ::kill(child.pid, SIGTERM);
  EXPECT_EQ(child.Wait(30s), 0);
}

}  // namespace
}  // namespace ooc::shade
