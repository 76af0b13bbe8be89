// What the service holds in memory for a session and for each of its robots. The
// registry (session_registry.h) owns them; robot updates (robot_updates.h) change
// robots; SessionManager solves plans.
//
// Lock order: the registry's table, then robots, then their session. A robot is
// changed by the holder of its claim (RobotClaim), which may wait on the store; its
// session's lock is taken briefly to add or drop it. A batch claims several robots,
// in address order.
#ifndef OPPORTUNE_SERVER_SESSION_STATE_H_
#define OPPORTUNE_SERVER_SESSION_STATE_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/synchronization/mutex.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/session_store.h"

namespace opportune::server {

// A robot as the store has confirmed it: memory holds nothing the store did not
// acknowledge (an update decides on a copy, which replaces this once stored).
struct RobotRecord {
  StoredRobot stored;
  std::optional<planning::Executor> executor;  // restored from `stored` when needed
  // The answer to update `stored.seq`, decoded from stored.last_response when first
  // needed (a replay, GetRobot): an update keeps no second copy of what it answered.
  std::optional<v1::ActionResponse> last;
  std::string last_update;  // its UpdateFingerprint, or ""
};

struct RobotState {
  absl::Mutex mu;
  bool claimed ABSL_GUARDED_BY(mu) = false;
  // Read and changed only by the holder of the robot's claim (or before the robot is
  // shared).
  RobotRecord record;
};

// Exclusive use of a robot while an update decides, stores and installs its record,
// store round trips included. Waited for with the caller's stop, so that no call
// waits past its deadline (or through a drain) behind another call's store I/O.
class RobotClaim {
 public:
  // The claim, or the stop's status once it answers non-OK while waiting (null:
  // wait as long as it takes).
  static absl::StatusOr<RobotClaim> Take(RobotState& robot, const StopFn& stop);
  RobotClaim(RobotClaim&& other) noexcept
      : robot_(std::exchange(other.robot_, nullptr)) {}
  RobotClaim& operator=(RobotClaim&&) = delete;
  RobotClaim(const RobotClaim&) = delete;
  ~RobotClaim();

 private:
  explicit RobotClaim(RobotState* robot) : robot_(robot) {}
  RobotState* robot_;
};

struct SessionState {
  std::string id;
  std::string tenant;
  int64_t created_unix_ms = 0;
  v1::CreateSessionRequest request;  // as stored: files by content or blob
  mutable absl::Mutex mu;
  std::shared_ptr<const planning::Plan> plan ABSL_GUARDED_BY(mu);
  v1::Session summary ABSL_GUARDED_BY(mu);  // filled when solved
  absl::flat_hash_map<std::string, std::shared_ptr<RobotState>> robots
      ABSL_GUARDED_BY(mu);
  // Ids being created (stored meanwhile, outside the lock): taken, and counted
  // against the session's robot limit.
  absl::flat_hash_set<std::string> creating ABSL_GUARDED_BY(mu);
  bool deleted ABSL_GUARDED_BY(mu) = false;
};

// A session as GetSession answers it.
v1::Session Describe(const SessionState& session) ABSL_LOCKS_EXCLUDED(session.mu);
// The executor mode of a request (`requested`, or the session's default when it is
// MODE_UNSPECIFIED).
planning::Mode ModeOf(const SessionState& session, int requested);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_STATE_H_
