// The ooc-shade subcommands of the rendering daemon: serve, and its shell client submit, status
// and fetch (docs/serve.md).
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <string_view>

#include "ooc/format/error.h"
#include "ooc/shade/service/job_options.h"
#include "ooc/shade/service/serve.h"
#include "render_flags.h"
#include "subcommands.h"

namespace ooc::shade::cmd {
namespace {

void AddClientFlags(CLI::App& cmd, ClientOptions& client) {
  if (const char* env = std::getenv("OOC_SHADE_SERVER")) client.server = env;
  cmd.add_option("--server", client.server,
                 "Daemon URL (default $OOC_SHADE_SERVER or http://127.0.0.1:8080)");
  cmd.add_option("--token-file", client.token_file, "File holding the daemon's Bearer token");
}

}  // namespace

Subcommand AddServeCommand(CLI::App& app) {
  struct State {
    ServeOptions serve;
    std::string on_term = "finish";
    long long result_ttl = 3600;
    double request_timeout = 10;  // seconds
  };
  auto s = std::make_shared<State>();
  ServeOptions& o = s->serve;
  CLI::App* cmd = app.add_subcommand("serve", "Run the HTTP/JSON rendering daemon (docs/serve.md)");
  cmd->add_option("--root", o.root, "Serve only archives under this folder")->required();
  cmd->add_option("--listen", o.listen, "HOST:PORT (default 127.0.0.1:8080; port 0 = any free port)");
  cmd->add_option("--token-file", o.token_file,
                  "Require 'Authorization: Bearer TOKEN' (needed off loopback)");
  cmd->add_option("--max-queue", o.max_queue, "Waiting jobs before 429 (default 16)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--result-ttl", s->result_ttl, "Seconds finished jobs are kept (default 3600)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--on-term", s->on_term, "SIGTERM: finish or cancel the running job (default finish)")
      ->check(CLI::IsMember({"finish", "cancel"}));
  cmd->add_option("--port-file", o.port_file, "Write the bound port here once listening");
  cmd->add_option("--device", o.device, "Vulkan device index or name substring");
  HttpLimits& l = o.limits;
  cmd->add_option("--max-body-bytes", l.max_body_bytes, "Request bodies beyond this get 413 (default 65536)")
      ->check(CLI::Range(std::size_t(1), std::size_t(1) << 30));
  cmd->add_option("--max-header-bytes", l.max_header_bytes,
                  "Request line + headers beyond this get 431 (default 16384)")
      ->check(CLI::Range(std::size_t(1024), std::size_t(1) << 20));
  cmd->add_option("--max-connections", l.max_connections,
                  "Open connections beyond this get 503 and are closed (default 1024)")
      ->check(CLI::Range(std::size_t(1), std::size_t(1) << 20));
  cmd->add_option("--max-connections-per-client", l.max_connections_per_client,
                  "Open connections from one IP address beyond this get 429 (default 256)")
      ->check(CLI::Range(std::size_t(1), std::size_t(1) << 20));
  cmd->add_option("--request-timeout", s->request_timeout,
                  "Seconds a connection has to send a whole request, idle wait included; then it "
                  "is closed (default 10)")
      ->check(CLI::Range(0.01, 3600.0));
  return {cmd, [s] {
            s->serve.on_term = s->on_term == "cancel" ? OnTerm::kCancel : OnTerm::kFinish;
            s->serve.result_ttl = std::chrono::seconds(s->result_ttl);
            s->serve.limits.request_timeout =
                std::chrono::milliseconds(static_cast<long long>(s->request_timeout * 1000));
            return RunServe(s->serve);
          }};
}

Subcommand AddSubmitCommand(CLI::App& app) {
  struct State {
    ClientOptions client;
    RenderFlags flags;
    bool json = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("submit", "Submit a render job to a daemon; prints its id");
  AddClientFlags(*cmd, s->client);
  cmd->add_option("--archive", s->flags.options.archive, "Archive path relative to the daemon's --root")
      ->required();
  AddRenderFlags(*cmd, RenderCommand::kSubmit, s->flags);
  cmd->add_flag("--json", s->json, "Print the server's answer as JSON");
  return {cmd, [s, cmd] {
            // The job holds the fields whose flags were given (--NAME, '-' for '_'); the daemon
            // fills in render's defaults for the others.
            auto given = [cmd](std::string_view field) {
              std::string flag = "--" + std::string(field);
              std::replace(flag.begin(), flag.end(), '_', '-');
              const CLI::Option* option = cmd->get_option_no_throw(flag);
              return option && option->count() > 0;
            };
            const nlohmann::json job = JobJson(s->flags.Resolve(), given, s->flags.device_budget);
            const nlohmann::json r = SubmitJob(s->client, job);
            if (s->json)
              std::cout << r.dump(2) << "\n";
            else
              std::cout << r.value("id", std::string()) << "\n";
            return 0;
          }};
}

Subcommand AddStatusCommand(CLI::App& app) {
  struct State {
    ClientOptions client;
    std::string id;
    bool json = false, wait = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("status", "Print a job's state and progress");
  AddClientFlags(*cmd, s->client);
  cmd->add_option("ID", s->id, "Job id")->required();
  cmd->add_flag("--json", s->json, "Print the status JSON");
  cmd->add_flag("--wait", s->wait, "Wait until the job is done, failed or cancelled");
  return {cmd, [s] {
            const nlohmann::json st = s->wait ? WaitForJob(s->client, s->id) : GetJobStatus(s->client, s->id);
            if (s->json)
              std::cout << st.dump(2) << "\n";
            else
              std::cout << st.value("state", std::string()) << " " << st.value("progress", 0.0) << "\n";
            return 0;
          }};
}

Subcommand AddFetchCommand(CLI::App& app) {
  struct State {
    ClientOptions client;
    std::string id, stats;
    std::filesystem::path output;
    bool wait = false;
  };
  auto s = std::make_shared<State>();
  CLI::App* cmd = app.add_subcommand("fetch", "Download a finished job's image (and stats)");
  AddClientFlags(*cmd, s->client);
  cmd->add_option("ID", s->id, "Job id")->required();
  cmd->add_option("-o,--output", s->output, "OpenEXR file to write")->required();
  cmd->add_option("--stats", s->stats, "Also write the stats JSON here");
  cmd->add_flag("--wait", s->wait, "Wait for the job to finish first");
  return {cmd, [s] {
            if (s->wait) {
              const nlohmann::json st = WaitForJob(s->client, s->id);
              if (st.value("state", std::string()) == "cancelled")
                ThrowBadArguments("job " + s->id + " was cancelled");
            }
            FetchJob(s->client, s->id, s->output, s->stats);
            return 0;
          }};
}

}  // namespace ooc::shade::cmd
