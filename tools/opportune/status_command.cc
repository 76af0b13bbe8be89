#include "tools/opportune/status_command.h"

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunStatus(const RemoteArgs& args) {
  return WithClient("status", args.connection, [&](client::Client& c) -> absl::Status {
    absl::StatusOr<v1::ServerStatus> s = c.GetServerStatus();
    if (!s.ok()) return s.status();
    auto cache = [](const v1::CacheStats& k) {
      return absl::StrFormat(
          "%d entries, %d hits, %d misses, %d evictions, %.1f of %.0f MiB", k.entries(),
          k.hits(), k.misses(), k.evictions(), double(k.bytes()) / (1 << 20),
          double(k.capacity_bytes()) / (1 << 20));
    };
    std::cout << "opportune-server " << s->version()
              << (s->serving() ? ", serving" : ", draining")
              << "\n  sessions: " << s->sessions() << ", robots: " << s->robots()
              << ", blobs: " << s->blobs() << ", open streams: " << s->open_streams()
              << "\n  automaton cache: " << cache(s->automaton_cache())
              << "\n  plan cache: " << cache(s->plan_cache()) << "\n";
    return absl::OkStatus();
  });
}

}  // namespace

Subcommand AddStatusCommand(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* status =
      app.add_subcommand("status", "The server's version, sessions and caches");
  AddConnection(status, args->connection);
  return {status, [args] { return RunStatus(*args); }};
}

}  // namespace opportune::cli
