#include "tests/server/local_cluster.h"

#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/util/text_file.h"

namespace opportune::testing {

absl::StatusOr<std::unique_ptr<LocalCluster>> LocalCluster::Start(
    int replicas, const std::vector<std::string>& server_args) {
  std::unique_ptr<LocalCluster> c(new LocalCluster());
  const std::string dir = MakeTempDir("cluster");
  const int redis_port = FreePort();
  c->redis_ = std::make_unique<ChildProcess>(std::vector<std::string>{
      "redis-server", "--port", absl::StrCat(redis_port), "--bind", "127.0.0.1", "--save",
      "", "--appendonly", "no"});
  if (!WaitForPort(redis_port))
    return absl::UnavailableError("redis-server did not listen");
  std::vector<std::string> args = server_args;
  args.push_back(absl::StrCat("--store=redis://127.0.0.1:", redis_port));
  std::string upstreams;
  for (int i = 0; i < replicas; ++i) {
    absl::StatusOr<std::unique_ptr<ServerProcess>> r;
    for (int attempt = 0; attempt < 50; ++attempt) {  // redis may still be starting
      r = ServerProcess::Start(MakeTempDir(absl::StrCat("replica", i)), args);
      if (r.ok()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!r.ok()) return r.status();
    absl::StrAppend(&upstreams, "server ", (*r)->target(),
                    " max_fails=1 fail_timeout=2s;\n    ");
    c->replicas_.push_back(*std::move(r));
  }
  std::string conf;
  if (absl::Status s = ReadTextFile(
          absl::StrCat(OPPORTUNE_SOURCE_DIR, "/deploy/nginx/opportune.conf"), conf);
      !s.ok()) {
    return s;
  }
  c->proxy_port_ = FreePort();
  conf =
      absl::StrReplaceAll(conf, {{"@DIR@", dir},
                                 {"@LISTEN@", absl::StrCat("127.0.0.1:", c->proxy_port_)},
                                 {"@UPSTREAMS@", upstreams}});
  std::ofstream(dir + "/nginx.conf") << conf;
  c->nginx_ = std::make_unique<ChildProcess>(std::vector<std::string>{
      "nginx", "-p", dir, "-c", dir + "/nginx.conf", "-e", dir + "/nginx-stderr.log"});
  // Connect only once nginx listens: a channel that met a refused connection waits
  // out gRPC's reconnect backoff.
  if (!WaitForPort(c->proxy_port_)) return absl::UnavailableError("nginx did not listen");
  absl::StatusOr<std::unique_ptr<client::Client>> probe =
      client::Client::Connect(c->ProxyOptions());
  if (!probe.ok()) return probe.status();
  absl::StatusOr<v1::ServerStatus> up;
  for (int i = 0; i < 100 && !(up = (*probe)->GetServerStatus()).ok(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  if (!up.ok()) {
    return absl::UnavailableError(
        absl::StrCat("the proxy did not come up: ", up.status().ToString()));
  }
  return c;
}

client::ClientOptions LocalCluster::ProxyOptions() const {
  client::ClientOptions options;
  options.target = absl::StrCat("127.0.0.1:", proxy_port_);
  options.deadline = std::chrono::milliseconds(10000);
  options.session_deadline = std::chrono::milliseconds(60000);
  return options;
}

int LocalCluster::ReplicaServingStreams() const {
  for (size_t i = 0; i < replicas_.size(); ++i) {
    absl::StatusOr<std::string> metrics = replicas_[i]->ScrapeMetrics();
    if (metrics.ok() &&
        metrics->find("opportune_stream_updates_total{code=\"OK\"}") != std::string::npos)
      return int(i);
  }
  return -1;
}

}  // namespace opportune::testing
