#include "server/robot_updates.h"

#include <algorithm>
#include <optional>
#include <random>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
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

namespace {

// Drawn for every creation: a robot deleted and created again under its id is told
// apart from the one before (SessionStore's compare-and-set), on every replica.
uint64_t NewIncarnation() {
  thread_local std::mt19937_64 rng{std::random_device{}()};
  uint64_t v = 0;
  while (v == 0) v = rng();  // 0 is "stored before incarnations"
  return v;
}

// The update a creation answers as seq 0: the start state, observed, no action. A
// GetAction with seq 0 repeats it exactly or reuses its seq.
std::string CreationUpdateFingerprint(const std::string& state) {
  v1::GetActionRequest update;
  update.set_state(state);
  return UpdateFingerprint(update);
}

absl::Status EnsureExecutor(const SessionState& session,
                            const std::shared_ptr<const Plan>& plan,
                            RobotRecord& record) {
  if (record.executor.has_value()) return absl::OkStatus();
  planning::Executor executor(plan, ModeOf(session, record.stored.mode));
  const StoredRobot& r = record.stored;
  absl::StatusOr<planning::Decision> d =
      executor.Restore(r.model_state, r.automaton_state,
                       static_cast<planning::Rule>(r.rule), r.aim, r.improved);
  if (!d.ok()) {
    return absl::DataLossError(absl::StrCat(
        "robot ", r.robot_id, " cannot be restored: ", d.status().message()));
  }
  record.executor = std::move(executor);
  return absl::OkStatus();
}

// The robot's last answer (RobotRecord::last), decoded from what it stores if it is
// not at hand; DATA_LOSS if the stored bytes are unreadable.
absl::StatusOr<const v1::ActionResponse*> LastAnswer(RobotRecord& record) {
  if (!record.last.has_value()) {
    absl::StatusOr<StoredAnswer> stored = DecodeStoredAnswer(record.stored.last_response);
    if (!stored.ok()) {
      return absl::DataLossError(absl::StrCat("the last answer of robot ",
                                              QuoteExcerpt(record.stored.robot_id),
                                              " is unreadable"));
    }
    record.last = std::move(stored->response);
  }
  return &*record.last;
}

absl::Status Concurrent(absl::Status s) {
  return s.code() == absl::StatusCode::kAborted ? rpc::WithReason(s, "CONCURRENT_UPDATE")
                                                : s;
}

bool Conflict(const absl::Status& s) {
  return s.code() == absl::StatusCode::kAborted ||
         s.code() == absl::StatusCode::kNotFound;
}

}  // namespace

absl::StatusOr<v1::Robot> RobotUpdates::Create(SessionState& session,
                                               const v1::CreateRobotRequest& request,
                                               const std::string& robot_id,
                                               size_t max_robots, const StopFn& stop) {
  const int mode = request.mode();
  absl::StatusOr<FreshStart> start =
      Start(session, request.state(), mode, request.with_node_probabilities(), stop);
  if (!start.ok()) return start.status();
  const planning::Decision& d = start->decision;
  auto robot = std::make_shared<RobotState>();  // not shared until added below
  RobotRecord& record = robot->record;
  StoredRobot& r = record.stored;
  r.session_id = session.id;
  r.robot_id = robot_id;
  r.incarnation = NewIncarnation();
  r.seq = 0;
  r.mode = mode;
  r.model_state = d.model_state;
  r.automaton_state = d.automaton_state;
  r.rule = static_cast<int>(d.rule);
  r.aim = d.aim;
  r.improved = d.improved;
  v1::ActionResponse& last = record.last.emplace();
  last.set_session_id(session.id);
  last.set_robot_id(robot_id);
  last.set_seq(0);
  *last.mutable_decision() = DecisionToProto(*start->plan, d);
  record.last_update = CreationUpdateFingerprint(request.state());
  r.last_response = EncodeStoredAnswer(last, record.last_update,
                                       CreationFingerprint(request, robot_id));
  record.executor = std::move(start->executor);
  // The per-node probabilities are the caller's view, not part of the stored answer.
  const v1::Robot out = RobotProto(session.id, robot_id, 0, mode,
                                   request.with_node_probabilities()
                                       ? DecisionToProto(*start->plan, d, true)
                                       : last.decision());
  absl::Status added = registry_.AddRobot(session, robot, max_robots);
  if (added.code() == absl::StatusCode::kAlreadyExists && !request.request_id().empty()) {
    return Recreated(session, request, robot_id, start->plan, added, stop);
  }
  if (!added.ok()) return added;
  return out;
}

absl::StatusOr<v1::Robot> RobotUpdates::Recreated(SessionState& session,
                                                  const v1::CreateRobotRequest& request,
                                                  const std::string& robot_id,
                                                  const std::shared_ptr<const Plan>& plan,
                                                  absl::Status exists,
                                                  const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<RobotState>> found =
      registry_.FindRobot(session, robot_id);
  if (!found.ok()) return exists;  // deleted meanwhile: the creation was not this one
  RobotState& robot = **found;
  absl::StatusOr<RobotClaim> claim = RobotClaim::Take(robot, stop);
  if (!claim.ok()) return claim.status();
  if (store_.shared()) {
    if (absl::StatusOr<bool> r = Refresh(session, robot); !r.ok()) return r.status();
  }
  RobotRecord& record = robot.record;
  absl::StatusOr<StoredAnswer> stored = DecodeStoredAnswer(record.stored.last_response);
  if (!stored.ok() || record.stored.seq != 0 ||
      stored->creation != CreationFingerprint(request, robot_id)) {
    return rpc::WithMessageSuffix(
        exists,
        "(a retry of a creation repeats its request_id, state and mode, and "
        "finds the robot only while it is at seq 0)");
  }
  v1::Decision decision = stored->response.decision();
  if (request.with_node_probabilities()) {  // as asked now, as a replay would
    if (absl::Status s = EnsureExecutor(session, plan, record); !s.ok()) return s;
    AddNodeProbabilities(*plan, *record.executor->last(), &decision);
  }
  return RobotProto(session.id, robot_id, 0, record.stored.mode, decision);
}

absl::StatusOr<v1::Robot> RobotUpdates::View(SessionState& session,
                                             const std::string& robot_id,
                                             const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<RobotState>> robot =
      registry_.FindRobot(session, robot_id);
  if (!robot.ok()) return robot.status();
  RobotState& r = **robot;
  absl::StatusOr<RobotClaim> claim = RobotClaim::Take(r, stop);
  if (!claim.ok()) return claim.status();
  if (store_.shared()) {  // another replica may have moved it: the store knows
    if (absl::StatusOr<bool> s = Refresh(session, r); !s.ok()) return s.status();
  }
  absl::StatusOr<const v1::ActionResponse*> last = LastAnswer(r.record);
  if (!last.ok()) return last.status();
  const StoredRobot& stored = r.record.stored;
  return RobotProto(session.id, robot_id, stored.seq, stored.mode, (*last)->decision());
}

absl::Status RobotUpdates::CheckUpdate(const SessionState& session,
                                       const v1::GetActionRequest& request) {
  // A robot keeps its own mode: the request's applies to stateless answers only.
  if (absl::Status s =
          CheckRequest(session, v1::MODE_UNSPECIFIED, request.with_node_probabilities());
      !s.ok()) {
    return s;
  }
  if (request.mode() < 0 || request.mode() > v1::MODE_MAX_PROBABILITY) {
    return UnknownMode(request.mode(), "mode");
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::ActionResponse> RobotUpdates::Act(SessionState& session,
                                                     const v1::GetActionRequest& request,
                                                     const StopFn& stop) {
  if (absl::Status s = CheckUpdate(session, request); !s.ok()) return s;
  // The plan before the robot's lock: a rebuild (after a restart) waits with this
  // caller's stop, and no other caller waits on this robot meanwhile.
  absl::StatusOr<std::shared_ptr<const Plan>> plan = plan_of_(session, stop);
  if (!plan.ok()) return plan.status();
  absl::StatusOr<std::shared_ptr<RobotState>> found =
      registry_.FindRobot(session, request.robot_id());
  if (!found.ok()) return found.status();
  RobotState& robot = **found;
  absl::StatusOr<RobotClaim> claim = RobotClaim::Take(robot, stop);
  if (!claim.ok()) return claim.status();
  bool refreshed = false;
  for (int attempt = 0;; ++attempt) {
    RobotRecord next;
    bool applied = false;
    absl::StatusOr<v1::ActionResponse> out =
        Decide(session, *plan, robot.record, request, next, &applied);
    if (applied) {
      absl::Status s = store_.UpdateRobot(next.stored, robot.record.stored.seq);
      if (s.ok()) {
        robot.record = std::move(next);
        return out;
      }
      // Another replica moved, deleted or re-created the robot first: decide again on
      // what the store holds (a replay, a refusal, or this step on the fresh state).
      if (!store_.shared() || !Conflict(s) || attempt == 3) return Concurrent(s);
    } else if (!store_.shared() || refreshed) {
      return out;
    }
    // On a shared store an update that does not apply may have met a robot that other
    // replicas moved on: decided again on the robot as stored before it is answered.
    refreshed = true;
    absl::StatusOr<bool> changed = Refresh(session, robot);
    if (!changed.ok()) return changed.status();
    if (!applied && !*changed) return out;
  }
}

std::vector<absl::StatusOr<v1::ActionResponse>> RobotUpdates::ActBatch(
    const std::vector<BatchItem>& items,
    const StopFn& stop) ABSL_NO_THREAD_SAFETY_ANALYSIS {
  std::vector<absl::StatusOr<v1::ActionResponse>> out(items.size(),
                                                      absl::UnknownError("not decided"));
  // What each update needs before any robot is locked: its checks, its session's plan
  // (solved again here if needed), its robot.
  std::vector<RobotState*> robot_of(items.size(), nullptr);
  std::vector<std::shared_ptr<const Plan>> plan_of(items.size());
  std::vector<std::shared_ptr<RobotState>> held;  // keeps them alive while locked
  for (size_t i = 0; i < items.size(); ++i) {
    SessionState& session = *items[i].session;
    const v1::GetActionRequest& request = *items[i].request;
    if (absl::Status s = CheckUpdate(session, request); !s.ok()) {
      out[i] = s;
      continue;
    }
    absl::StatusOr<std::shared_ptr<const Plan>> plan = plan_of_(session, stop);
    if (!plan.ok()) {
      out[i] = plan.status();
      continue;
    }
    absl::StatusOr<std::shared_ptr<RobotState>> robot =
        registry_.FindRobot(session, request.robot_id());
    if (!robot.ok()) {
      out[i] = robot.status();
      continue;
    }
    plan_of[i] = *std::move(plan);
    robot_of[i] = robot->get();
    held.push_back(*std::move(robot));
  }
  std::vector<RobotState*> locked;
  for (RobotState* r : robot_of) {
    if (r != nullptr) locked.push_back(r);
  }
  std::sort(locked.begin(), locked.end());  // address order: no two batches deadlock
  locked.erase(std::unique(locked.begin(), locked.end()), locked.end());
  std::vector<RobotClaim> claims;
  claims.reserve(locked.size());
  for (RobotState* r : locked) {
    absl::StatusOr<RobotClaim> claim = RobotClaim::Take(*r, stop);
    if (!claim.ok()) {  // stopped while waiting: nothing of the batch is applied
      for (size_t i = 0; i < items.size(); ++i) {
        if (robot_of[i] != nullptr) out[i] = claim.status();
      }
      return out;
    }
    claims.push_back(*std::move(claim));
  }

  // Each robot's updates are decided in order, each on the robot as the one before it
  // left it (its record, or what an earlier update of the batch made of it); what
  // they make replaces the records only once the store has committed them all.
  absl::flat_hash_map<RobotState*, RobotRecord> next_of;
  std::vector<bool> on_commit(items.size(), false);  // answers that need the commit
  auto decide_all = [&]() {
    next_of.clear();
    absl::flat_hash_set<RobotState*> changed;
    for (size_t i = 0; i < items.size(); ++i) {
      RobotState* r = robot_of[i];
      if (r == nullptr) continue;
      auto it = next_of.find(r);
      RobotRecord& current = it != next_of.end() ? it->second : r->record;
      RobotRecord next;
      bool applied = false;
      out[i] = Decide(*items[i].session, plan_of[i], current, *items[i].request, next,
                      &applied);
      if (applied) {
        next_of.insert_or_assign(r, std::move(next));
        changed.insert(r);
      }
      // A replay or a refusal after an update of this batch answers what is not
      // stored yet: it stands or falls with the commit.
      on_commit[i] = changed.contains(r);
    }
    return changed;
  };
  absl::flat_hash_set<RobotState*> changed = decide_all();
  if (store_.shared()) {
    // Updates that did not apply may have met robots other replicas moved on: their
    // robots are read again, and the batch decided again if any had moved.
    bool moved = false;
    for (size_t i = 0; i < items.size(); ++i) {
      if (robot_of[i] == nullptr || on_commit[i]) continue;
      absl::StatusOr<bool> m = Refresh(*items[i].session, *robot_of[i]);
      if (!m.ok()) out[i] = m.status();
      moved = moved || (m.ok() && *m);
    }
    if (moved) changed = decide_all();
  }
  std::vector<RobotWrite> writes;
  for (RobotState* r : locked) {
    if (changed.contains(r)) writes.push_back({next_of[r].stored, r->record.stored.seq});
  }
  const absl::Status committed = store_.UpdateRobots(writes);
  if (committed.ok()) {
    for (RobotState* r : locked) {
      if (changed.contains(r)) r->record = std::move(next_of[r]);
    }
  } else {
    for (size_t i = 0; i < items.size(); ++i) {
      if (on_commit[i]) out[i] = Concurrent(committed);
    }
  }
  claims.clear();
  // Another replica moved or deleted one of the robots: the batch is decided again one
  // update at a time, each resolving its own conflict as a single update does.
  if (!committed.ok() && store_.shared() && Conflict(committed)) {
    for (size_t i = 0; i < items.size(); ++i) {
      if (robot_of[i] != nullptr)
        out[i] = Act(*items[i].session, *items[i].request, stop);
    }
  }
  return out;
}

absl::StatusOr<bool> RobotUpdates::Refresh(SessionState& session, RobotState& robot) {
  RobotRecord& record = robot.record;
  absl::StatusOr<StoredRobot> fresh =
      store_.LoadRobot(record.stored.session_id, record.stored.robot_id);
  if (!fresh.ok()) {
    if (fresh.status().code() == absl::StatusCode::kNotFound) {  // deleted elsewhere
      registry_.DropRobot(session, record.stored.robot_id);
      return RobotNotFound(session.id, record.stored.robot_id);
    }
    return fresh.status();
  }
  if (fresh->seq == record.stored.seq &&
      fresh->incarnation == record.stored.incarnation) {
    return false;
  }
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(fresh->last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(fresh->robot_id), " is unreadable"));
  }
  record.stored = *std::move(fresh);
  record.last = std::move(last->response);
  record.last_update = std::move(last->update);
  record.executor.reset();  // restored from the fresh state when next needed
  return true;
}

absl::StatusOr<v1::ActionResponse> RobotUpdates::Decide(
    SessionState& session, const std::shared_ptr<const Plan>& plan_ptr,
    RobotRecord& record, const v1::GetActionRequest& request, RobotRecord& after,
    bool* applied) const {
  *applied = false;
  const Plan& plan = *plan_ptr;
  const uint64_t current = record.stored.seq;
  std::string fingerprint = UpdateFingerprint(request);
  absl::string_view last = record.last_update;
  if (last.empty() && current == 0 && request.seq() == 0) {
    // A creation stored before creations had fingerprints: seq 0 repeats it only with
    // its start state, observed, without an action.
    absl::StatusOr<mdp::StateIndex> s = mdp::ParseState(plan.model(), request.state());
    const bool same = s.ok() && *s == record.stored.model_state &&
                      request.action().empty() && !request.resync();
    last = same ? absl::string_view(fingerprint) : "another update";
  }
  absl::StatusOr<SequenceStep> step =
      CheckSequence(record.stored.robot_id, current, request.seq(), last, fingerprint);
  if (!step.ok()) return step.status();
  if (*step == SequenceStep::kReplay) {  // a retry of the last update: the same answer
    absl::StatusOr<const v1::ActionResponse*> last_answer = LastAnswer(record);
    if (!last_answer.ok()) return last_answer.status();
    v1::ActionResponse replay = **last_answer;
    replay.set_replayed(true);
    if (request.with_node_probabilities()) {  // as asked now: the robot is still there
      if (absl::Status s = EnsureExecutor(session, plan_ptr, record); !s.ok()) return s;
      AddNodeProbabilities(plan, *record.executor->last(), replay.mutable_decision());
    }
    return replay;
  }
  if (absl::Status s = EnsureExecutor(session, plan_ptr, record); !s.ok()) return s;
  absl::StatusOr<mdp::StateIndex> next = mdp::ParseState(plan.model(), request.state());
  if (!next.ok()) {
    return BadField(absl::InvalidArgumentError(next.status().message()), "state",
                    "BAD_STATE");
  }
  planning::Executor stepped = *record.executor;
  absl::StatusOr<planning::Decision> d;
  if (request.resync()) {
    const uint32_t q = plan.Step(record.stored.automaton_state, *next);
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
  StoredRobot& r = after.stored;
  r = record.stored;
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
  after.executor = std::move(stepped);
  after.last_update = std::move(fingerprint);  // `last`: decoded from the stored bytes
  *applied = true;
  if (request.with_node_probabilities()) {
    AddNodeProbabilities(plan, *d, out.mutable_decision());
  }
  return out;
}

}  // namespace opportune::server
