// Robots: created at a start state, moved by updates, read back. An update is the
// robot's next sequence number with what it observed and did (CheckSequence decides:
// apply, replay the last answer, or refuse); it is applied to a copy of the executor
// and takes effect only once the store has it, by compare-and-set on the robot's
// sequence number. On a shared store a lost compare-and-set means another replica
// moved the robot: it is read again and the update decided on the fresh state.
//
// Independent of gRPC: tests drive it with a store and a plan (robot_updates_test).
#ifndef OPPORTUNE_SERVER_ROBOT_UPDATES_H_
#define OPPORTUNE_SERVER_ROBOT_UPDATES_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/session_registry.h"
#include "server/session_state.h"
#include "server/session_store.h"

namespace opportune::server {

class RobotUpdates {
 public:
  // A session's plan, solved (again) if needed.
  using PlanOf = std::function<absl::StatusOr<std::shared_ptr<const planning::Plan>>(
      SessionState& session, const StopFn& stop)>;

  RobotUpdates(SessionStore& store, SessionRegistry& registry, PlanOf plan_of)
      : store_(store), registry_(registry), plan_of_(std::move(plan_of)) {}

  // A fresh run at `state` (nothing satisfied yet) in `mode`: the plan, an executor
  // and its first decision (new robots, stateless actions). Refuses a mode or
  // per-node probabilities the session does not compute (CheckRequest).
  struct FreshStart {
    std::shared_ptr<const planning::Plan> plan;
    planning::Executor executor;
    planning::Decision decision;
  };
  absl::StatusOr<FreshStart> Start(SessionState& session, const std::string& state,
                                   int mode, bool with_node_probabilities,
                                   const StopFn& stop);

  // A new robot at request.state() with sequence number 0, named `robot_id` (already
  // checked; the request's may be empty).
  absl::StatusOr<v1::Robot> Create(SessionState& session,
                                   const v1::CreateRobotRequest& request,
                                   const std::string& robot_id, size_t max_robots,
                                   const StopFn& stop);
  // One update of a robot of `session` (request.robot_id() is not empty).
  absl::StatusOr<v1::ActionResponse> Act(SessionState& session,
                                         const v1::GetActionRequest& request,
                                         const StopFn& stop);
  // The robot as GetRobot answers it (read again from a shared store).
  absl::StatusOr<v1::Robot> View(SessionState& session, const std::string& robot_id);
  // Puts the robot back to what the store holds (after a group commit failed).
  void Reload(SessionState& session, const std::string& robot_id);

  // OK when the session computes what a request asks for: the probabilities `mode`
  // plays by (MODE_UNSPECIFIED: the session's mode), and per-node probabilities.
  static absl::Status CheckRequest(const SessionState& session, int mode,
                                   bool with_node_probabilities);

 private:
  // One update under the robot's lock; Act retries it after a lost compare-and-set.
  absl::StatusOr<v1::ActionResponse> Apply(SessionState& session, RobotState& robot,
                                           const v1::GetActionRequest& request,
                                           const StopFn& stop)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);
  // Reads the robot again from the store; ROBOT_NOT_FOUND (and dropped) if deleted.
  absl::Status Refresh(SessionState& session, RobotState& robot)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);
  // The robot's executor, restored from its stored state if needed.
  absl::Status EnsureExecutor(SessionState& session, RobotState& robot,
                              const StopFn& stop) ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);

  SessionStore& store_;
  SessionRegistry& registry_;
  PlanOf plan_of_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_ROBOT_UPDATES_H_
