// What the service holds in memory for a session and for each of its robots. The
// registry (session_registry.h) owns them; robot updates (robot_updates.h) change
// robots; SessionManager solves plans.
//
// Lock order: the registry's table, then a robot, then its session: robots are
// created and refreshed under their own lock, and take the session's lock briefly to
// be added or dropped.
#ifndef OPPORTUNE_SERVER_SESSION_STATE_H_
#define OPPORTUNE_SERVER_SESSION_STATE_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/synchronization/mutex.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"
#include "server/session_store.h"

namespace opportune::server {

struct RobotState {
  absl::Mutex mu;
  StoredRobot stored ABSL_GUARDED_BY(mu);
  std::unique_ptr<planning::Executor> executor ABSL_GUARDED_BY(mu);  // null until used
  v1::ActionResponse last ABSL_GUARDED_BY(mu);
  std::string last_update ABSL_GUARDED_BY(mu);  // its UpdateFingerprint, or ""
};

struct SessionState {
  std::string id;
  std::string tenant;
  int64_t created_unix_ms = 0;
  v1::CreateSessionRequest request;  // as stored: files by content or blob
  absl::Mutex solve_mu;              // one solve at a time per session
  mutable absl::Mutex mu;
  std::shared_ptr<const planning::Plan> plan ABSL_GUARDED_BY(mu);
  v1::Session summary ABSL_GUARDED_BY(mu);  // filled when solved
  absl::flat_hash_map<std::string, std::shared_ptr<RobotState>> robots
      ABSL_GUARDED_BY(mu);
  bool deleted ABSL_GUARDED_BY(mu) = false;
};

// A session as GetSession answers it.
v1::Session Describe(const SessionState& session) ABSL_LOCKS_EXCLUDED(session.mu);
// The executor mode of a request (`requested`, or the session's default when it is
// MODE_UNSPECIFIED).
planning::Mode ModeOf(const SessionState& session, int requested);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_STATE_H_
