// A durable redis-server for fault tests: its files in a directory of the test's
// (appendonly yes, appendfsync always: a write Redis acknowledged survives its
// SIGKILL), on a loopback port it keeps across restarts, and the faults a test
// inflicts on it: kill -9 and restart on the same port and files, a stall (SIGSTOP)
// and its end (SIGCONT). The process is killed (SIGKILL, after a SIGCONT) and reaped
// when the object dies, and dies with the thread that started it (PR_SET_PDEATHSIG:
// start and restart it from the test's main thread).
#ifndef OPPORTUNE_TESTS_SERVER_DURABLE_REDIS_H_
#define OPPORTUNE_TESTS_SERVER_DURABLE_REDIS_H_

#include <sys/types.h>

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace opportune::testing {

class DurableRedis {
 public:
  // Starts redis-server with its files (and its log, redis.log) in `dir` (created if
  // needed) and waits (bounded) until it answers PING.
  static absl::StatusOr<std::unique_ptr<DurableRedis>> Start(const std::string& dir,
                                                             int port = 0);
  ~DurableRedis();
  DurableRedis(const DurableRedis&) = delete;
  DurableRedis& operator=(const DurableRedis&) = delete;

  int port() const { return port_; }
  std::string url() const;
  pid_t pid() const { return pid_; }

  // SIGKILL, and reaps it (bounded).
  absl::Status Kill();
  // After Kill: the same port and files again, answering PING (bounded wait).
  absl::Status Restart();
  // SIGSTOP / SIGCONT: Redis keeps its connections but answers nothing meanwhile.
  void Pause();
  void Resume();
  // PING answered with PONG within `timeout_ms` (not while it loads its files).
  bool Answers(int timeout_ms = 500) const;

 private:
  DurableRedis() = default;
  absl::Status Launch();

  std::string dir_;
  int port_ = 0;
  pid_t pid_ = -1;
};

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_DURABLE_REDIS_H_
