#include "server/robot_updates.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "core/mdp/mdp.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "server/service_errors.h"
#include "server/session_views.h"
#include "server/stored_answer.h"
#include "server/update_sequence.h"

namespace opportune::server {

using planning::Plan;

absl::Status RobotUpdates::CheckRequest(const SessionState& session, int mode,
                                        bool with_node_probabilities) {
  const v1::SessionOptions& options = session.request.options();
  if (absl::Status s = CheckMode(mode == v1::MODE_UNSPECIFIED ? options.mode() : mode,
                                 ComputesImprovementProbabilities(options), "mode");
      !s.ok()) {
    return s;
  }
  if (with_node_probabilities && !options.node_probabilities()) {
    return NodeProbabilitiesNotComputed();
  }
  return absl::OkStatus();
}

absl::StatusOr<RobotUpdates::FreshStart> RobotUpdates::Start(SessionState& session,
                                                             const std::string& state,
                                                             int mode,
                                                             bool with_node_probabilities,
                                                             const StopFn& stop) {
  if (absl::Status s = CheckRequest(session, mode, with_node_probabilities); !s.ok()) {
    return s;
  }
  absl::StatusOr<std::shared_ptr<const Plan>> plan = plan_of_(session, stop);
  if (!plan.ok()) return plan.status();
  absl::StatusOr<mdp::StateIndex> s = mdp::ParseState((*plan)->model(), state);
  if (!s.ok()) {
    return BadField(absl::InvalidArgumentError(s.status().message()), "state",
                    "BAD_STATE");
  }
  planning::Executor executor(*plan, ModeOf(session, mode));
  absl::StatusOr<planning::Decision> d = executor.Start(*s);
  // NotFound is the plan's "not solved from this state"; anything else (a mode the
  // plan cannot serve, which CheckRequest refuses first) keeps its own code and words.
  if (!d.ok() && d.status().code() != absl::StatusCode::kNotFound) return d.status();
  if (!d.ok()) {
    return BadField(absl::FailedPreconditionError(absl::StrCat(
                        "state ", (*plan)->model().StateName(*s),
                        " is not among the session's starts: ", d.status().message())),
                    "state", "STATE_NOT_PLANNED");
  }
  return FreshStart{*std::move(plan), std::move(executor), *std::move(d)};
}

absl::StatusOr<v1::Robot> RobotUpdates::Create(SessionState& session,
                                               const v1::CreateRobotRequest& request,
                                               const std::string& robot_id,
                                               size_t max_robots, const StopFn& stop) {
  const int mode = request.mode();
  absl::StatusOr<FreshStart> start =
      Start(session, request.state(), mode, request.with_node_probabilities(), stop);
  if (!start.ok()) return start.status();
  const planning::Decision& d = start->decision;
  auto robot = std::make_shared<RobotState>();
  absl::MutexLock robot_lock(&robot->mu);
  StoredRobot& r = robot->stored;
  r.session_id = session.id;
  r.robot_id = robot_id;
  r.seq = 0;
  r.mode = mode;
  r.model_state = d.model_state;
  r.automaton_state = d.automaton_state;
  r.rule = static_cast<int>(d.rule);
  r.aim = d.aim;
  r.improved = d.improved;
  robot->last.set_session_id(session.id);
  robot->last.set_robot_id(robot_id);
  robot->last.set_seq(0);
  *robot->last.mutable_decision() = DecisionToProto(*start->plan, d);
  r.last_response = EncodeStoredAnswer(robot->last, "");
  robot->executor = std::make_unique<planning::Executor>(std::move(start->executor));
  // The per-node probabilities are the caller's view, not part of the stored answer.
  const v1::Robot out = RobotProto(session.id, robot_id, 0, mode,
                                   request.with_node_probabilities()
                                       ? DecisionToProto(*start->plan, d, true)
                                       : robot->last.decision());
  if (absl::Status s = registry_.AddRobot(session, robot, max_robots); !s.ok()) return s;
  return out;
}

absl::StatusOr<v1::Robot> RobotUpdates::View(SessionState& session,
                                             const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<RobotState>> robot =
      registry_.FindRobot(session, robot_id);
  if (!robot.ok()) return robot.status();
  RobotState& r = **robot;
  absl::MutexLock lock(&r.mu);
  if (store_.shared()) {  // another replica may have moved it: the store knows
    if (absl::Status s = Refresh(session, r); !s.ok()) return s;
  }
  return RobotProto(session.id, robot_id, r.stored.seq, r.stored.mode, r.last.decision());
}

absl::StatusOr<v1::ActionResponse> RobotUpdates::Act(SessionState& session,
                                                     const v1::GetActionRequest& request,
                                                     const StopFn& stop) {
  // A robot keeps its own mode: the request's applies to stateless answers only.
  if (absl::Status s =
          CheckRequest(session, v1::MODE_UNSPECIFIED, request.with_node_probabilities());
      !s.ok()) {
    return s;
  }
  if (request.mode() < 0 || request.mode() > v1::MODE_MAX_PROBABILITY) {
    return UnknownMode(request.mode(), "mode");
  }
  absl::StatusOr<std::shared_ptr<RobotState>> found =
      registry_.FindRobot(session, request.robot_id());
  if (!found.ok()) return found.status();
  RobotState& robot = **found;
  absl::MutexLock lock(&robot.mu);
  for (int attempt = 0;; ++attempt) {
    absl::StatusOr<v1::ActionResponse> out = Apply(session, robot, request, stop);
    // Another replica moved the robot first (shared store): read it again and decide
    // on the fresh state (a replay, a stale or a skipped update, or this step again).
    if (out.ok() || !store_.shared() || attempt == 3 ||
        (out.status().code() != absl::StatusCode::kAborted &&
         out.status().code() != absl::StatusCode::kNotFound)) {
      return out;
    }
    if (absl::Status s = Refresh(session, robot); !s.ok()) return s;
  }
}

void RobotUpdates::Reload(SessionState& session, const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<RobotState>> robot =
      registry_.FindRobot(session, robot_id);
  if (!robot.ok()) return;
  absl::MutexLock lock(&(*robot)->mu);
  Refresh(session, **robot).IgnoreError();
}

absl::Status RobotUpdates::Refresh(SessionState& session, RobotState& robot) {
  absl::StatusOr<StoredRobot> fresh =
      store_.LoadRobot(robot.stored.session_id, robot.stored.robot_id);
  if (!fresh.ok()) {
    if (fresh.status().code() == absl::StatusCode::kNotFound) {  // deleted elsewhere
      registry_.DropRobot(session, robot.stored.robot_id);
      return RobotNotFound(session.id, robot.stored.robot_id);
    }
    return fresh.status();
  }
  if (fresh->seq == robot.stored.seq) return absl::OkStatus();
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(fresh->last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(fresh->robot_id), " is unreadable"));
  }
  robot.stored = *std::move(fresh);
  robot.last = std::move(last->response);
  robot.last_update = std::move(last->update);
  robot.executor.reset();  // restored from the fresh state when next needed
  return absl::OkStatus();
}

absl::Status RobotUpdates::EnsureExecutor(SessionState& session, RobotState& robot,
                                          const StopFn& stop) {
  if (robot.executor != nullptr) return absl::OkStatus();
  absl::StatusOr<std::shared_ptr<const Plan>> plan = plan_of_(session, stop);
  if (!plan.ok()) return plan.status();
  auto executor =
      std::make_unique<planning::Executor>(*plan, ModeOf(session, robot.stored.mode));
  const StoredRobot& r = robot.stored;
  absl::StatusOr<planning::Decision> d =
      executor->Restore(r.model_state, r.automaton_state,
                        static_cast<planning::Rule>(r.rule), r.aim, r.improved);
  if (!d.ok()) {
    return absl::DataLossError(absl::StrCat(
        "robot ", r.robot_id, " cannot be restored: ", d.status().message()));
  }
  robot.executor = std::move(executor);
  return absl::OkStatus();
}

absl::StatusOr<v1::ActionResponse> RobotUpdates::Apply(
    SessionState& session, RobotState& robot, const v1::GetActionRequest& request,
    const StopFn& stop) {
  const uint64_t current = robot.stored.seq;
  std::string fingerprint = UpdateFingerprint(request);
  absl::StatusOr<SequenceStep> step = CheckSequence(
      robot.stored.robot_id, current, request.seq(), robot.last_update, fingerprint);
  if (!step.ok()) return step.status();
  if (*step == SequenceStep::kReplay) {  // a retry of the last update: the same answer
    v1::ActionResponse replay = robot.last;
    replay.set_replayed(true);
    if (request.with_node_probabilities()) {  // as asked now: the robot is still there
      if (absl::Status s = EnsureExecutor(session, robot, stop); !s.ok()) return s;
      AddNodeProbabilities(robot.executor->plan(), *robot.executor->last(),
                           replay.mutable_decision());
    }
    return replay;
  }
  if (absl::Status s = EnsureExecutor(session, robot, stop); !s.ok()) return s;
  const Plan& plan = robot.executor->plan();
  absl::StatusOr<mdp::StateIndex> next = mdp::ParseState(plan.model(), request.state());
  if (!next.ok()) {
    return BadField(absl::InvalidArgumentError(next.status().message()), "state",
                    "BAD_STATE");
  }
  // Step a copy: the robot changes only once the update is stored.
  planning::Executor stepped = *robot.executor;
  absl::StatusOr<planning::Decision> d;
  if (request.resync()) {
    const uint32_t q = plan.Step(robot.stored.automaton_state, *next);
    d = stepped.Resync(*next, q);
    if (!d.ok()) {
      return BadField(absl::FailedPreconditionError(absl::StrCat(
                          "cannot resynchronise at ", plan.model().StateName(*next), ": ",
                          d.status().message())),
                      "state", "STATE_NOT_PLANNED");
    }
  } else {
    d = stepped.Observe(*next, request.action());
  }
  if (!d.ok()) {
    const bool impossible = d.status().code() == absl::StatusCode::kFailedPrecondition;
    return BadField(d.status(), impossible ? "state" : "action",
                    impossible ? "IMPOSSIBLE_OBSERVATION" : "BAD_ACTION");
  }
  StoredRobot r = robot.stored;
  r.seq = request.seq();
  r.model_state = d->model_state;
  r.automaton_state = d->automaton_state;
  r.rule = static_cast<int>(d->rule);
  r.aim = d->aim;
  r.improved = d->improved;
  v1::ActionResponse out;
  out.set_session_id(session.id);
  out.set_robot_id(r.robot_id);
  out.set_seq(r.seq);
  *out.mutable_decision() = DecisionToProto(plan, *d);
  r.last_response = EncodeStoredAnswer(out, fingerprint);
  if (absl::Status s = store_.UpdateRobot(r, current); !s.ok()) {
    return s.code() == absl::StatusCode::kAborted
               ? rpc::WithReason(s, "CONCURRENT_UPDATE")
               : s;
  }
  robot.stored = std::move(r);
  *robot.executor = std::move(stepped);
  robot.last = out;
  robot.last_update = std::move(fingerprint);
  if (request.with_node_probabilities()) {
    AddNodeProbabilities(plan, *d, out.mutable_decision());
  }
  return out;
}

}  // namespace opportune::server
