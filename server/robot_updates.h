// Robots: created at a start state, moved by updates, read back. An update is the
// robot's next sequence number with what it observed and did (CheckSequence decides:
// apply, replay the last answer, or refuse). It is decided on a copy of the robot's
// record, and the copy replaces the record only once the store has it, by
// compare-and-set on the robot's incarnation and sequence number: memory never holds
// what the store did not acknowledge, so nothing unconfirmed is ever replayed.
//
// On a shared store other replicas move, delete and re-create robots: a lost
// compare-and-set, and any answer that is not a fresh application (a replay, a
// sequence refused), is decided again on the robot as the store holds it now.
//
// Independent of gRPC: tests drive it with a store and a plan (robot_updates_test).
#ifndef OPPORTUNE_SERVER_ROBOT_UPDATES_H_
#define OPPORTUNE_SERVER_ROBOT_UPDATES_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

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
  // checked; the request's may be empty). A retry of a creation with a request_id
  // answers the robot it made while that robot is still at seq 0.
  absl::StatusOr<v1::Robot> Create(SessionState& session,
                                   const v1::CreateRobotRequest& request,
                                   const std::string& robot_id, size_t max_robots,
                                   const StopFn& stop);
  // One update of a robot of `session` (request.robot_id() is not empty).
  absl::StatusOr<v1::ActionResponse> Act(SessionState& session,
                                         const v1::GetActionRequest& request,
                                         const StopFn& stop);
  // Updates of robots (each of a session of the caller's; updates of one robot in
  // order), stored in one commit (SessionStore::UpdateRobots) before any answer is
  // returned. If the commit fails, every update it carried answers with its error
  // and no robot changes; on a shared store, if another replica moved one of the
  // robots meanwhile, the batch is decided again update by update.
  struct BatchItem {
    SessionState* session;
    const v1::GetActionRequest* request;
  };
  std::vector<absl::StatusOr<v1::ActionResponse>> ActBatch(
      const std::vector<BatchItem>& items, const StopFn& stop);
  // The robot as GetRobot answers it (read again from a shared store).
  absl::StatusOr<v1::Robot> View(SessionState& session, const std::string& robot_id,
                                 const StopFn& stop = nullptr);

  // OK when the session computes what a request asks for: the probabilities `mode`
  // plays by (MODE_UNSPECIFIED: the session's mode), and per-node probabilities.
  static absl::Status CheckRequest(const SessionState& session, int mode,
                                   bool with_node_probabilities);

 private:
  // What one update does to the robot `record` holds: the answer, and when the update
  // applies (*applied set), the robot after it in `after`. `record` is left as it was
  // but for its executor, restored from what it stores if it had none.
  absl::StatusOr<v1::ActionResponse> Decide(
      SessionState& session, const std::shared_ptr<const planning::Plan>& plan,
      RobotRecord& record, const v1::GetActionRequest& request, RobotRecord& after,
      bool* applied) const;
  // The checks of an update that need no robot: the session serves what it asks.
  static absl::Status CheckUpdate(const SessionState& session,
                                  const v1::GetActionRequest& request);
  // Reads the robot again from the store: whether it differed from memory (another
  // incarnation or seq); ROBOT_NOT_FOUND (and dropped) if deleted.
  // The caller holds the robot's claim.
  absl::StatusOr<bool> Refresh(SessionState& session, RobotState& robot);
  // The retry of a creation with a request_id: the robot it made, if it is that one
  // and still at seq 0; otherwise `exists` (ROBOT_EXISTS).
  absl::StatusOr<v1::Robot> Recreated(SessionState& session,
                                      const v1::CreateRobotRequest& request,
                                      const std::string& robot_id,
                                      const std::shared_ptr<const planning::Plan>& plan,
                                      absl::Status exists, const StopFn& stop);

  SessionStore& store_;
  SessionRegistry& registry_;
  PlanOf plan_of_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_ROBOT_UPDATES_H_
