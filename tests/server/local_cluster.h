// A scale-out stack on loopback, as deploy/ describes it for a cluster: redis-server,
// N opportune-server replicas on the shared Redis store, and nginx in front routing
// gRPC by the session header with consistent hashing (deploy/nginx/opportune.conf, the
// shipped config). Used by the failover test and the cluster benchmark; everything
// stops with the object (and dies with the process that started it).
#ifndef OPPORTUNE_TESTS_SERVER_LOCAL_CLUSTER_H_
#define OPPORTUNE_TESTS_SERVER_LOCAL_CLUSTER_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "clients/cpp/opportune_client.h"
#include "tests/server/server_process.h"

namespace opportune::testing {

class LocalCluster {
 public:
  // Starts Redis, `replicas` servers (each also given `server_args`) and nginx, and
  // waits until a call through the proxy succeeds.
  static absl::StatusOr<std::unique_ptr<LocalCluster>> Start(
      int replicas, const std::vector<std::string>& server_args = {});

  // Client options that reach the replicas through the proxy.
  client::ClientOptions ProxyOptions() const;
  std::vector<std::unique_ptr<ServerProcess>>& replicas() { return replicas_; }
  // The replica that has answered stream updates (from its metrics), or -1.
  int ReplicaServingStreams() const;

 private:
  LocalCluster() = default;
  std::unique_ptr<ChildProcess> redis_;
  std::vector<std::unique_ptr<ServerProcess>> replicas_;
  std::unique_ptr<ChildProcess> nginx_;
  int proxy_port_ = 0;
};

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_LOCAL_CLUSTER_H_
