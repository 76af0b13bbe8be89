// The service's state and logic, independent of the transport: sessions (a model, a
// preference specification, options and the solved plan), their robots (one executor
// and one sequence number each), and the store that makes all of it survive restarts.
// Specifications compile in SpecificationCompiler (the automaton cache), plans solve in
// PlanSolver (limits, single flight, the plan cache), views are session_views.h, and
// errors service_errors.h. The gRPC layer (planner_service) authenticates,
// streams and maps errors; everything here returns absl::Status with the request
// field and reason attached (proto/status_details.h).
//
// Thread-safe. Locks: the session table, then one session (its robots and plan), then
// one robot; a plan is solved under the session's solve lock only, so other sessions
// and other robots never wait for it.
#ifndef OPPORTUNE_SERVER_SESSION_MANAGER_H_
#define OPPORTUNE_SERVER_SESSION_MANAGER_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/metrics.h"
#include "server/plan_solver.h"
#include "server/session_store.h"
#include "server/specification_compiler.h"

namespace opportune::server {

class SessionManager {
 public:
  // Loads every stored session and robot (their plans are rebuilt on first use).
  static absl::StatusOr<std::unique_ptr<SessionManager>> Create(
      std::unique_ptr<SessionStore> store, ServerLimits limits, Metrics* metrics);

  // Blobs: the upload handler hashes and checks; this stores.
  absl::StatusOr<bool> HasBlob(const std::string& sha256);
  absl::Status PutBlob(const std::string& sha256, const std::string& data);
  const ServerLimits& limits() const { return limits_; }

  // A rejected specification is a response with its error; a stopped call (deadline,
  // cancellation, drain) is that status.
  absl::StatusOr<v1::ValidateSpecificationResponse> ValidateSpecification(
      const v1::Specification& spec, const StopFn& stop = nullptr);

  absl::StatusOr<v1::Session> CreateSession(const std::string& tenant,
                                            const v1::CreateSessionRequest& request,
                                            const ProgressFn& progress,
                                            const StopFn& stop);
  absl::StatusOr<v1::Session> GetSession(const std::string& tenant,
                                         const std::string& id);
  absl::StatusOr<std::vector<v1::Session>> ListSessions(const std::string& tenant);
  absl::Status DeleteSession(const std::string& tenant, const std::string& id);

  absl::StatusOr<v1::Robot> CreateRobot(const std::string& tenant,
                                        const v1::CreateRobotRequest& request,
                                        const StopFn& stop);
  absl::StatusOr<v1::Robot> GetRobot(const std::string& tenant,
                                     const std::string& session_id,
                                     const std::string& robot_id);
  absl::StatusOr<std::vector<v1::Robot>> ListRobots(const std::string& tenant,
                                                    const std::string& session_id);
  absl::Status DeleteRobot(const std::string& tenant, const std::string& session_id,
                           const std::string& robot_id);

  // One robot update (seq, observed state, action taken), or a stateless answer when
  // robot_id is empty.
  absl::StatusOr<v1::ActionResponse> Act(const std::string& tenant,
                                         const v1::GetActionRequest& request,
                                         const StopFn& stop);
  // Act for each request in order, their writes made durable in one commit
  // (SessionStore::WriteGroup) before any answer is returned. If that commit fails,
  // every update it carried answers with its error and the robots are read back from
  // the store, as if none had been applied; on a shared store, if another replica
  // moved one of the robots meanwhile, the batch is then applied update by update.
  std::vector<absl::StatusOr<v1::ActionResponse>> ActBatch(
      const std::string& tenant, const std::vector<v1::GetActionRequest>& requests,
      const StopFn& stop);

  absl::StatusOr<v1::ExportAutomatonResponse> ExportAutomaton(
      const std::string& tenant, const v1::ExportAutomatonRequest& request);
  absl::StatusOr<v1::CompareOutcomesResponse> CompareOutcomes(
      const std::string& tenant, const v1::CompareOutcomesRequest& request);

  v1::ServerStatus Status();
  uint64_t num_sessions() const;
  uint64_t num_robots() const { return robots_total_; }

 private:
  struct Robot {
    absl::Mutex mu;
    StoredRobot stored ABSL_GUARDED_BY(mu);
    std::unique_ptr<planning::Executor> executor ABSL_GUARDED_BY(mu);  // null until used
    v1::ActionResponse last ABSL_GUARDED_BY(mu);
    std::string last_update ABSL_GUARDED_BY(mu);  // its UpdateFingerprint, or ""
  };
  struct Session {
    std::string id;
    std::string tenant;
    int64_t created_unix_ms = 0;
    v1::CreateSessionRequest request;  // as stored: files by content or blob
    absl::Mutex solve_mu;              // one solve at a time per session
    mutable absl::Mutex mu;
    std::shared_ptr<const planning::Plan> plan ABSL_GUARDED_BY(mu);
    v1::Session summary ABSL_GUARDED_BY(mu);  // filled when solved
    absl::flat_hash_map<std::string, std::shared_ptr<Robot>> robots ABSL_GUARDED_BY(mu);
    bool deleted ABSL_GUARDED_BY(mu) = false;
  };

  SessionManager(std::unique_ptr<SessionStore> store, ServerLimits limits,
                 Metrics* metrics);

  // The automaton of a session's specification (from the cache, or compiled again).
  absl::StatusOr<std::shared_ptr<const preferences::PreferenceAutomaton>>
  SessionAutomaton(const std::string& tenant, const std::string& session_id);
  // The session's plan, solving it again if needed (after a restart).
  absl::StatusOr<std::shared_ptr<const planning::Plan>> EnsurePlan(Session& session,
                                                                   const StopFn& stop);
  // With a shared store, `confirm` also asks the store whether the session still
  // exists (another replica may have deleted it) and forgets it here if not. Robot
  // updates skip that round trip: their compare-and-set finds deleted robots anyway.
  absl::StatusOr<std::shared_ptr<Session>> FindSession(const std::string& tenant,
                                                       const std::string& id,
                                                       bool confirm = true);
  // A robot as GetRobot answers it (read again from a shared store).
  absl::StatusOr<v1::Robot> RobotView(Session& session, const std::string& robot_id);
  // Drops a session from memory (deleted here or, with a shared store, elsewhere).
  void Forget(Session& session) ABSL_LOCKS_EXCLUDED(mu_, session.mu);
  // A fresh run at `state` (nothing satisfied yet) in the requested mode: the plan,
  // an executor and its first decision (new robots, stateless actions).
  struct FreshStart {
    std::shared_ptr<const planning::Plan> plan;
    planning::Executor executor;
    planning::Decision decision;
  };
  absl::StatusOr<FreshStart> StartAt(Session& session, const std::string& state, int mode,
                                     const StopFn& stop);
  absl::StatusOr<std::shared_ptr<Robot>> FindRobot(Session& session,
                                                   const std::string& robot_id);
  // A stored session with its stored robots, in memory (no plan or executors yet): the
  // one way sessions are loaded (at start, adopted from a shared store, listed).
  static absl::StatusOr<std::shared_ptr<Session>> SessionFromStore(
      StoredSession stored, std::vector<StoredRobot> robots);
  static absl::StatusOr<std::shared_ptr<Robot>> RobotFromStore(StoredRobot stored);
  // A session another replica created, loaded from the (shared) store.
  absl::StatusOr<std::shared_ptr<Session>> Adopt(const std::string& id);
  // One robot update under the robot's lock; Act retries it after a lost
  // compare-and-set on a shared store.
  absl::StatusOr<v1::ActionResponse> ApplyUpdate(Session& session, Robot& robot,
                                                 const v1::GetActionRequest& request,
                                                 const StopFn& stop)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);
  // Reads the robot again from the store (shared stores: another replica moved it).
  absl::Status RefreshRobot(Session& session, Robot& robot)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);
  // The robot's executor, restored from its stored state if needed.
  absl::Status EnsureExecutor(Session& session, Robot& robot, const StopFn& stop)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(robot.mu);
  static v1::Session Describe(const Session& session) ABSL_LOCKS_EXCLUDED(session.mu);
  static planning::Mode ModeOf(const Session& session, int requested);

  std::unique_ptr<SessionStore> store_;
  const ServerLimits limits_;
  SpecificationCompiler compiler_;  // specifications and the automaton cache
  PlanSolver solver_;               // limits, single flight, the plan cache

  mutable absl::Mutex mu_;
  absl::flat_hash_map<std::string, std::shared_ptr<Session>> sessions_
      ABSL_GUARDED_BY(mu_);
  std::atomic<uint64_t> robots_total_{0};
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_MANAGER_H_
