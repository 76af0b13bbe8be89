// A fleet driven through faults (a store killed or stalled, the server killed), as a
// careful client drives it: every robot update is resent, with the same seq and
// payload, after any transient error (UNAVAILABLE, DEADLINE_EXCEEDED, ABORTED, ...,
// a broken stream) until it is answered OK, and only then is the next one sent. Each
// OK answer is an acknowledgement, recorded with its seq, decision and `replayed`
// flag; an answer no retry can change (FAILED_PRECONDITION: SKIPPED_SEQUENCE,
// STALE_SEQUENCE, ...) stops that robot and is recorded with its details.
//
// The service promises that an update is acknowledged only once stored, that what the
// store did not confirm is never replayed, and that every acknowledged update is found
// afterwards, none applied twice (docs/service.md, "Sessions, robots, sequence
// numbers"). A sequence refusal of the next update (SKIPPED_SEQUENCE: the server
// expects an update the client had acknowledged) is such a loss: it is recorded with
// what was lost, and the client resumes from the server's expected_seq, so the fleet
// keeps meeting the faults that follow. ExpectEveryAcknowledgedUpdateStored checks
// the promises once the faults are over, and says for each robot what was lost.
//
// Robots follow trajectories planned here with the local executor (the oracle): valid
// observations of the model (the recommended action, a successor the model allows;
// a robot that cannot move any more is carried to a state it can move from, resync),
// each with the decision the server must answer. Robots on one path share one client
// thread: the batch path sends one StreamActionBatches message with the next update
// of each of its robots per round; the unary path calls GetAction per robot; the
// stream path sends one StreamActions update per robot and reads its answer.
// OPPORTUNE_FAULT_TRACE=1 in the environment prints every error a client sees, with
// its time.
#ifndef OPPORTUNE_TESTS_SERVER_FAULT_FLEET_H_
#define OPPORTUNE_TESTS_SERVER_FAULT_FLEET_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "clients/cpp/opportune_client.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::testing {

struct FaultRobot {
  std::string id;
  std::string start;                     // its state at seq 0
  std::vector<v1::RobotUpdate> updates;  // seq i + 1 at [i]
  std::vector<v1::Decision> expected;    // the local executor's decision after each
};

// `robots` trajectories of `steps` updates for `session`, from `seed`.
std::vector<FaultRobot> PlanFaultRobots(const std::shared_ptr<const planning::Plan>& plan,
                                        planning::Mode mode, const std::string& session,
                                        int robots, uint64_t steps, uint64_t seed);
absl::Status CreateFaultRobots(client::Client& client, const std::string& session,
                               const std::vector<FaultRobot>& robots);

enum class UpdatePath { kBatches, kUnary, kStream };
const char* PathName(UpdatePath path);

// What both fault tests drive: the running example (PO2, allow positive) as a session
// on `server`, 8 robots with `steps`-update trajectories from `seed`, and their paths
// (4 in batches, 2 unary, 2 on a stream).
struct FaultSetup {
  client::ClientOptions options;  // the fleet's deadlines
  std::string session;
  std::vector<FaultRobot> robots;
  std::vector<UpdatePath> paths;
};
absl::StatusOr<FaultSetup> SetUpFaultFleet(const client::ClientOptions& server,
                                           uint64_t steps, uint64_t seed);

struct Acknowledgement {
  uint64_t seq = 0;
  v1::Decision decision;
  bool replayed = false;
  int64_t at_ms = 0;  // since the fleet was made
  int sends = 0;      // how often the client sent the update (1: never resent)
};

// An answer that no retry can make OK.
struct Refusal {
  uint64_t seq = 0;  // of the refused update
  absl::Status status;
  int64_t at_ms = 0;
  // For a sequence refusal with the server's expected_seq: the acknowledged updates
  // the server does not have (expected_seq and later), as "seq 5 replayed=true at
  // 0.61 s (...)", and the seq the client resumed at (expected_seq), else 0.
  std::string lost;
  uint64_t resumed_at = 0;
};

// What one robot's client saw.
struct RobotLog {
  UpdatePath path = UpdatePath::kUnary;
  std::vector<Acknowledgement> acks;  // in the order received
  // Sequence refusals (SKIPPED_SEQUENCE, STALE_SEQUENCE) after which the client
  // resumed from the server's expected_seq, as a client resumes from GetRobot; and at
  // most one other refusal, which stopped the robot.
  std::vector<Refusal> refusals;
  size_t resumed_acks = 0;  // acks[0, resumed_acks) came before the last resume
  // An update sent whose fate the client never learned (it stopped at the budget).
  uint64_t unresolved_seq = 0;
  // Answers that contradict the protocol or the oracle (seq echo, decision).
  std::vector<std::string> anomalies;
};

class FaultFleet {
 public:
  // `paths[i]` is robot i's path. `pace`: the pause after each round of a path;
  // `budget`: how long the fleet may drive at most (then every client gives up).
  FaultFleet(client::ClientOptions options, std::string session,
             std::vector<FaultRobot> robots, std::vector<UpdatePath> paths,
             std::chrono::milliseconds pace, std::chrono::milliseconds budget);
  // Abandons the clients' updates in flight (a test that failed midway) and joins them.
  ~FaultFleet();
  FaultFleet(const FaultFleet&) = delete;
  FaultFleet& operator=(const FaultFleet&) = delete;

  void Start();
  // A moment of the run (a fault), for the report: "0.4 s after redis SIGKILL #1".
  void Note(const std::string& event);
  // Waits until every path has `more` acknowledgements beyond those it has now, or no
  // robot left to drive, at most `timeout`; false on timeout.
  bool WaitForProgress(int more, std::chrono::milliseconds timeout);
  // No new updates; each client resolves the update it has in flight (retries it to
  // an answer, within the budget), then stops. Joins the clients.
  void Stop();

  // Acknowledgements, replays (and those answered to an update's first send: the
  // server retried its own store write), refusals and errors by code and reason, per
  // path.
  std::string Summary() const;
  // With the faults over: for every robot, GetRobot's seq is its last acknowledged
  // seq, retrying that update is a replay of the acknowledged decision, and the next
  // update applies (with the oracle's decision); every acknowledgement agreed with
  // the oracle and no robot was refused. Each failure names the robot, the seqs, when
  // they were acknowledged (relative to the noted faults) and what the server says.
  void ExpectEveryAcknowledgedUpdateStored(client::Client& client);

  const std::vector<RobotLog>& logs() const { return logs_; }
  int64_t NowMs() const;

 private:
  struct Driven {
    size_t robot;
    uint64_t next = 1;      // the seq to send
    bool in_doubt = false;  // `next` was sent and not yet answered OK
    int sends = 0;          // of `next`
    bool done = false;
  };
  // One path's client: its robots' updates, round after round.
  void Drive(UpdatePath path, std::vector<size_t> robots);
  // An answer for `d`'s update `d.next`: an acknowledgement, a transient error (sent
  // again), a sequence refusal (resumed from the server's expected_seq, a few times)
  // or another refusal (the robot stops).
  void Answered(Driven& d, const absl::StatusOr<v1::ActionResponse>& answer,
                bool& had_error);
  void CountError(UpdatePath path, const absl::Status& status);
  std::string When(int64_t at_ms) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  bool Active(const Driven& d) const;

  const client::ClientOptions options_;
  const std::string session_;
  const std::vector<FaultRobot> robots_;
  const std::vector<UpdatePath> paths_;
  const std::chrono::milliseconds pace_;
  const std::chrono::milliseconds budget_;
  const std::chrono::steady_clock::time_point epoch_;

  std::atomic<bool> stopping_{false};
  std::atomic<bool> abandoned_{false};
  std::map<UpdatePath, std::atomic<int>> acked_;
  std::map<UpdatePath, std::atomic<int>> active_;  // robots still driven
  std::vector<std::thread> threads_;

  mutable absl::Mutex mu_;
  std::vector<RobotLog> logs_;  // written under mu_ while the clients run
  std::vector<std::pair<int64_t, std::string>> events_ ABSL_GUARDED_BY(mu_);
  std::map<UpdatePath, std::map<std::string, int>> errors_ ABSL_GUARDED_BY(mu_);
};

// "CODE REASON expected_seq=N current_seq=M: message" for a status from the server.
std::string DescribeStatus(const absl::Status& status);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_FAULT_FLEET_H_
