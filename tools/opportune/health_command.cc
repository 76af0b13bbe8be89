#include "tools/opportune/health_command.h"

#include <chrono>
#include <iostream>
#include <memory>

#include "grpc/health/v1/health.grpc.pb.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunHealth(const RemoteArgs& args) {
  client::ClientOptions options = args.connection;
  options.deadline = std::chrono::milliseconds(5000);
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(options);
  if (!c.ok()) return FailRemote("health", c.status());
  auto stub = grpc::health::v1::Health::NewStub((*c)->channel());
  grpc::ClientContext context;
  (*c)->Prepare(context, "", options.deadline);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status s =
      stub->Check(&context, grpc::health::v1::HealthCheckRequest(), &response);
  if (!s.ok()) {
    std::cout << "UNREACHABLE: " << s.error_message() << "\n";
    return 1;
  }
  std::cout << grpc::health::v1::HealthCheckResponse::ServingStatus_Name(
                   response.status())
            << "\n";
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

}  // namespace

Subcommand AddHealthCommand(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* health = app.add_subcommand(
      "health",
      "Probe a server with the standard gRPC health protocol: prints SERVING and exits "
      "0,\n"
      "or prints the status and exits 1 (for container health checks and probes).");

  AddConnection(health, args->connection);
  return {health, [args] { return RunHealth(*args); }};
}

}  // namespace opportune::cli
