// Starts the real opportune-server binary on an ephemeral loopback port for a test,
// and stops it (SIGTERM, then SIGKILL after a bounded wait) when the object dies.
#ifndef OPPORTUNE_TESTS_SERVER_SERVER_PROCESS_H_
#define OPPORTUNE_TESTS_SERVER_SERVER_PROCESS_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "clients/cpp/opportune_client.h"
#include "core/planning/plan.h"
#include "tests/support/examples.h"

namespace opportune::testing {

// A fresh directory under the test's temporary directory.
std::string MakeTempDir(const std::string& name);

// A loopback port nothing listens on now.
int FreePort();
// Waits (bounded: 10 s) until something accepts TCP connections on the loopback port.
bool WaitForPort(int port);

// A helper program (redis-server, nginx) run for a test, output discarded; it dies
// with the test and is stopped (SIGTERM) with the object.
class ChildProcess {
 public:
  explicit ChildProcess(std::vector<std::string> argv);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

 private:
  pid_t pid_ = -1;
};

// How a server is started besides its flags.
struct LaunchOptions {
  // NAME=VALUE entries added to the server's environment (OPPORTUNE_<FLAG> overrides).
  std::vector<std::string> env;
  // At most this many more threads and processes for the server's user than it has
  // now (RLIMIT_NPROC, as a container's pids limit bounds a server; 0: no limit). The
  // kernel does not hold root to RLIMIT_NPROC, so a test running as root starts the
  // server as a user id of its own that no process has (with nobody's group; its
  // directory is handed to that user), so that servers of tests running side by side
  // do not spend each other's threads.
  int max_user_threads = 0;
  // > 0: the server runs under this address-space limit (ulimit -v).
  uint64_t address_space_bytes = 0;
};

class ServerProcess {
 public:
  // `args` come after the test's own --listen, --port-file and --metrics-listen.
  // `address_space_bytes` > 0 runs the server under that limit (ulimit -v).
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(
      const std::string& dir, const std::vector<std::string>& args, int port = 0,
      uint64_t address_space_bytes = 0);
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(
      const std::string& dir, const std::vector<std::string>& args,
      const LaunchOptions& launch, int port = 0);
  ~ServerProcess();

  int port() const { return port_; }
  int metrics_port() const { return metrics_port_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }
  pid_t pid() const { return pid_; }
  const std::string& log_file() const { return log_; }

  // Sends a signal; Wait reaps the process (bounded) and gives its exit status, or
  // -signal if it died of one.
  void Signal(int signal);
  absl::StatusOr<int> Wait(int timeout_ms = 20000);

  client::ClientOptions ClientOptionsFor(const std::string& token = "") const;
  absl::StatusOr<std::unique_ptr<client::Client>> Connect(
      const std::string& token = "") const;
  // GET /metrics from the server's metrics endpoint.
  absl::StatusOr<std::string> ScrapeMetrics() const;

 private:
  ServerProcess() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  int metrics_port_ = 0;
  std::string log_;
  bool reaped_ = false;
};

v1::CreateSessionRequest RunningExampleRequest(const std::string& spec = "po1.pref");
// The running example solved here, from every state, as the server solves a session
// (and as `opportune plan` does): the oracle the service's answers are compared with.
// With `probabilities`: also p* and p*_W, as a session with
// improvement_probabilities and node_probabilities has them.
std::shared_ptr<const planning::Plan> RunningExamplePlan(const std::string& spec,
                                                         bool probabilities = false);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_SERVER_PROCESS_H_
