#include "server/session_manager.h"

#include <algorithm>
#include <chrono>
#include <random>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/automata/dfa_export.h"
#include "core/preferences/preference_export.h"
#include "core/preferences/specification.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "server/decision_proto.h"
#include "server/model_source.h"
#include "server/service_errors.h"
#include "server/session_views.h"
#include "server/stored_answer.h"
#include "server/update_sequence.h"

namespace opportune::server {

using rpc::WithReason;
namespace {

using planning::Plan;
using preferences::PreferenceAutomaton;

std::string RandomId(absl::string_view prefix) {
  static std::mutex mu;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard<std::mutex> lock(mu);
  return absl::StrCat(prefix, absl::Hex(rng(), absl::kZeroPad16));
}

bool ValidRobotId(absl::string_view id) {
  return !id.empty() && id.size() <= 128 && std::all_of(id.begin(), id.end(), [](char c) {
    return absl::ascii_isalnum(c) || c == '-' || c == '_' || c == '.';
  });
}

// Replaces inline files by blobs (stored once, shared by every session that uses them).
absl::Status MoveInlineToBlobs(v1::ModelSource& source, SessionStore& store) {
  auto move = [&](v1::Content* c) -> absl::Status {
    if (c->source_case() != v1::Content::kInline) return absl::OkStatus();
    const std::string sha = Sha256Hex(c->inline_());
    if (absl::Status s = store.PutBlob(sha, c->inline_()); !s.ok()) return s;
    c->set_blob_sha256(sha);
    return absl::OkStatus();
  };
  switch (source.format_case()) {
    case v1::ModelSource::kJson:
      return move(source.mutable_json());
    case v1::ModelSource::kGridworld:
      return move(source.mutable_gridworld());
    case v1::ModelSource::kPrism: {
      absl::Status s = move(source.mutable_prism()->mutable_tra());
      if (s.ok()) s = move(source.mutable_prism()->mutable_lab());
      if (s.ok() && source.prism().has_sta())
        s = move(source.mutable_prism()->mutable_sta());
      return s;
    }
    case v1::ModelSource::FORMAT_NOT_SET:
      break;
  }
  return absl::OkStatus();
}

}  // namespace

SessionManager::SessionManager(std::unique_ptr<SessionStore> store, ServerLimits limits,
                               Metrics* metrics)
    : store_(std::move(store)),
      limits_(limits),
      compiler_(limits.automaton_cache_bytes),
      solver_(*store_, compiler_, limits, metrics) {}

absl::StatusOr<std::unique_ptr<SessionManager>> SessionManager::Create(
    std::unique_ptr<SessionStore> store, ServerLimits limits, Metrics* metrics) {
  std::unique_ptr<SessionManager> m(
      new SessionManager(std::move(store), limits, metrics));
  absl::StatusOr<std::vector<StoredSession>> sessions = m->store_->LoadSessions();
  if (!sessions.ok()) return sessions.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = m->store_->LoadRobots();
  if (!robots.ok()) return robots.status();
  absl::flat_hash_map<std::string, std::vector<StoredRobot>> robots_of;
  for (StoredRobot& r : *robots) robots_of[r.session_id].push_back(std::move(r));
  absl::MutexLock lock(&m->mu_);
  for (StoredSession& s : *sessions) {
    std::vector<StoredRobot> its = std::move(robots_of[s.id]);
    m->robots_total_ += its.size();  // robots of deleted sessions are not loaded
    absl::StatusOr<std::shared_ptr<Session>> session =
        SessionFromStore(std::move(s), std::move(its));
    if (!session.ok()) return session.status();
    const std::string id = (*session)->id;
    m->sessions_[id] = *std::move(session);
  }
  return m;
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::SessionFromStore(
    StoredSession stored, std::vector<StoredRobot> robots) {
  auto session = std::make_shared<Session>();
  session->id = std::move(stored.id);
  session->tenant = std::move(stored.tenant);
  session->created_unix_ms = stored.created_unix_ms;
  if (!session->request.ParseFromString(stored.request)) {
    return absl::DataLossError(
        absl::StrCat("stored session ", QuoteExcerpt(session->id), " is unreadable"));
  }
  // Robots are built before the session is locked: the lock order is robot, then
  // session (CreateRobot, RefreshRobot), never the other way round.
  std::vector<std::pair<std::string, std::shared_ptr<Robot>>> loaded;
  for (StoredRobot& r : robots) {
    std::string id = r.robot_id;
    absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(std::move(r));
    if (!robot.ok()) return robot.status();
    loaded.emplace_back(std::move(id), *std::move(robot));
  }
  absl::MutexLock lock(&session->mu);
  for (auto& [id, robot] : loaded) session->robots[id] = std::move(robot);
  return session;
}

absl::StatusOr<std::shared_ptr<SessionManager::Robot>> SessionManager::RobotFromStore(
    StoredRobot stored) {
  auto robot = std::make_shared<Robot>();
  absl::MutexLock lock(&robot->mu);
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(stored.last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(stored.robot_id), " is unreadable"));
  }
  robot->last = std::move(last->response);
  robot->last_update = std::move(last->update);
  robot->stored = std::move(stored);
  return robot;
}

absl::StatusOr<bool> SessionManager::HasBlob(const std::string& sha256) {
  return store_->HasBlob(sha256);
}

absl::Status SessionManager::PutBlob(const std::string& sha256, const std::string& data) {
  return store_->PutBlob(sha256, data);
}

absl::StatusOr<v1::ValidateSpecificationResponse> SessionManager::ValidateSpecification(
    const v1::Specification& spec, const StopFn& stop) {
  return compiler_.Validate(spec, stop);
}

v1::Session SessionManager::Describe(const Session& session) {
  absl::MutexLock lock(&session.mu);
  v1::Session out = session.summary;
  out.set_id(session.id);
  out.set_tenant(session.tenant);
  out.set_display_name(session.request.display_name());
  *out.mutable_options() = session.request.options();
  out.set_created_unix_ms(session.created_unix_ms);
  out.set_solved(session.plan != nullptr);
  out.set_robots(static_cast<int32_t>(session.robots.size()));
  return out;
}

absl::StatusOr<v1::Session> SessionManager::CreateSession(
    const std::string& tenant, const v1::CreateSessionRequest& request,
    const ProgressFn& progress, const StopFn& stop) {
  if (num_sessions() >= limits_.max_sessions) {
    return WithReason(absl::ResourceExhaustedError(absl::StrCat(
                          "this server holds its limit of ", limits_.max_sessions,
                          " sessions; delete some first")),
                      "TOO_MANY_SESSIONS");
  }
  absl::StatusOr<SolvedPlan> solved = solver_.Solve(request, progress, stop);
  if (!solved.ok()) return solved.status();

  auto session = std::make_shared<Session>();
  session->id = RandomId("s-");
  session->tenant = tenant;
  session->created_unix_ms = absl::ToUnixMillis(absl::Now());
  session->request = request;
  if (absl::Status s = MoveInlineToBlobs(*session->request.mutable_model(), *store_);
      !s.ok()) {
    return s;
  }

  const v1::Session summary =
      SummarizeSolved(*solved, ModeOf(*session, v1::MODE_UNSPECIFIED));
  {
    absl::MutexLock lock(&session->mu);
    session->plan = solved->plan;
    session->summary = summary;
  }
  StoredSession stored{session->id, tenant, session->created_unix_ms,
                       session->request.SerializeAsString()};
  if (absl::Status s = store_->PutSession(stored); !s.ok()) return s;
  {
    absl::MutexLock lock(&mu_);
    sessions_[session->id] = session;
  }
  return Describe(*session);
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::FindSession(
    const std::string& tenant, const std::string& id, bool confirm) {
  std::shared_ptr<Session> found;
  {
    absl::ReaderMutexLock lock(&mu_);
    auto it = sessions_.find(id);
    if (it != sessions_.end()) found = it->second;
  }
  if (found != nullptr && confirm && store_->shared() && found->tenant == tenant) {
    absl::StatusOr<StoredSession> stored = store_->LoadSession(id);
    if (!stored.ok()) {
      if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
      Forget(*found);  // deleted through another replica
      return SessionNotFound(id);
    }
  }
  if (found == nullptr && store_->shared()) {
    absl::StatusOr<std::shared_ptr<Session>> adopted = Adopt(id);
    if (!adopted.ok() && adopted.status().code() != absl::StatusCode::kNotFound) {
      return adopted.status();
    }
    if (adopted.ok()) found = *adopted;
  }
  // Another tenant's session is reported exactly like a missing one.
  if (found == nullptr || found->tenant != tenant) return SessionNotFound(id);
  return found;
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::Adopt(
    const std::string& id) {
  absl::StatusOr<StoredSession> stored = store_->LoadSession(id);
  if (!stored.ok()) return stored.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = store_->LoadRobotsOf(id);
  if (!robots.ok()) return robots.status();
  absl::StatusOr<std::shared_ptr<Session>> adopted =
      SessionFromStore(*std::move(stored), *std::move(robots));
  if (!adopted.ok()) return adopted.status();
  std::shared_ptr<Session> session = *std::move(adopted);
  absl::MutexLock lock(&mu_);
  auto [it, inserted] = sessions_.try_emplace(id, session);
  if (inserted) {
    absl::MutexLock session_lock(&session->mu);
    robots_total_ += session->robots.size();
  }
  return it->second;  // another thread may have adopted it first
}

uint64_t SessionManager::num_sessions() const {
  absl::ReaderMutexLock lock(&mu_);
  return sessions_.size();
}

absl::StatusOr<std::shared_ptr<const Plan>> SessionManager::EnsurePlan(
    Session& session, const StopFn& stop) {
  {
    absl::MutexLock lock(&session.mu);
    if (session.plan != nullptr) return session.plan;
  }
  absl::MutexLock solve_lock(&session.solve_mu);
  {
    absl::MutexLock lock(&session.mu);
    if (session.plan != nullptr) return session.plan;  // solved while we waited
  }
  absl::StatusOr<SolvedPlan> solved = solver_.Solve(session.request, nullptr, stop);
  if (!solved.ok()) {
    return absl::Status(
        solved.status().code(),
        absl::StrCat("rebuilding session ", session.id, ": ", solved.status().message()));
  }
  const v1::Session summary =
      SummarizeSolved(*solved, ModeOf(session, v1::MODE_UNSPECIFIED));
  absl::MutexLock lock(&session.mu);
  session.plan = solved->plan;
  session.summary = summary;
  return session.plan;
}

absl::StatusOr<v1::Session> SessionManager::GetSession(const std::string& tenant,
                                                       const std::string& id) {
  absl::StatusOr<std::shared_ptr<Session>> s = FindSession(tenant, id);
  if (!s.ok()) return s.status();
  return Describe(**s);
}

absl::StatusOr<std::vector<v1::Session>> SessionManager::ListSessions(
    const std::string& tenant) {
  std::vector<std::shared_ptr<Session>> mine;
  {
    absl::ReaderMutexLock lock(&mu_);
    for (const auto& [id, s] : sessions_) {
      if (s->tenant == tenant) mine.push_back(s);
    }
  }
  if (store_->shared()) {
    // The store is the truth: sessions created through other replicas are listed
    // (as stored: not solved here), those deleted elsewhere are forgotten.
    absl::StatusOr<std::vector<StoredSession>> stored = store_->LoadSessions();
    if (!stored.ok()) return stored.status();
    absl::flat_hash_map<std::string, std::shared_ptr<Session>> held;
    for (std::shared_ptr<Session>& s : mine) held[s->id] = std::move(s);
    mine.clear();
    for (StoredSession& st : *stored) {
      if (st.tenant != tenant) continue;
      auto it = held.find(st.id);
      if (it != held.end()) {
        mine.push_back(std::move(it->second));
        held.erase(it);
        continue;
      }
      absl::StatusOr<std::vector<StoredRobot>> robots = store_->LoadRobotsOf(st.id);
      if (!robots.ok()) return robots.status();
      absl::StatusOr<std::shared_ptr<Session>> other =
          SessionFromStore(std::move(st), *std::move(robots));
      if (!other.ok()) return other.status();
      mine.push_back(*std::move(other));  // described, not adopted
    }
    for (auto& [id, gone] : held) Forget(*gone);
  }
  std::sort(mine.begin(), mine.end(),
            [](const auto& a, const auto& b) { return a->id < b->id; });
  std::vector<v1::Session> out;
  out.reserve(mine.size());
  for (const auto& s : mine) out.push_back(Describe(*s));
  return out;
}

void SessionManager::Forget(Session& session) {
  size_t robots = 0;
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return;
    session.deleted = true;
    robots = session.robots.size();
  }
  robots_total_ -= robots;
  absl::MutexLock lock(&mu_);
  sessions_.erase(session.id);
}

absl::Status SessionManager::DeleteSession(const std::string& tenant,
                                           const std::string& id) {
  absl::StatusOr<std::shared_ptr<Session>> s = FindSession(tenant, id);
  if (!s.ok()) return s.status();
  if (absl::Status st = store_->DeleteSession(id); !st.ok()) return st;
  Forget(**s);
  return absl::OkStatus();
}

planning::Mode SessionManager::ModeOf(const Session& session, int requested) {
  const int mode =
      requested != v1::MODE_UNSPECIFIED ? requested : session.request.options().mode();
  return mode == v1::MODE_ALLOW_POSITIVE ? planning::Mode::kAllowPositive
                                         : planning::Mode::kAlmostSureOnly;
}

absl::StatusOr<std::shared_ptr<SessionManager::Robot>> SessionManager::FindRobot(
    Session& session, const std::string& robot_id) {
  {
    absl::MutexLock lock(&session.mu);
    auto it = session.robots.find(robot_id);
    if (it != session.robots.end()) return it->second;
  }
  if (store_->shared()) {  // created through another replica?
    absl::StatusOr<StoredRobot> stored = store_->LoadRobot(session.id, robot_id);
    if (stored.ok()) {
      absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(*std::move(stored));
      if (!robot.ok()) return robot.status();
      absl::MutexLock lock(&session.mu);
      auto [it, inserted] = session.robots.try_emplace(robot_id, *robot);
      if (inserted) ++robots_total_;
      return it->second;
    }
    if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
  }
  return RobotNotFound(session.id, robot_id);
}

absl::StatusOr<SessionManager::FreshStart> SessionManager::StartAt(
    Session& session, const std::string& state, int mode, const StopFn& stop) {
  if (mode < 0 || mode > v1::MODE_ALLOW_POSITIVE) {
    return UnknownMode(mode, "mode");
  }
  absl::StatusOr<std::shared_ptr<const Plan>> plan = EnsurePlan(session, stop);
  if (!plan.ok()) return plan.status();
  absl::StatusOr<mdp::StateIndex> s = mdp::ParseState((*plan)->model(), state);
  if (!s.ok()) {
    return BadField(absl::InvalidArgumentError(s.status().message()), "state",
                    "BAD_STATE");
  }
  planning::Executor executor(*plan, ModeOf(session, mode));
  absl::StatusOr<planning::Decision> d = executor.Start(*s);
  if (!d.ok()) {
    return BadField(absl::FailedPreconditionError(absl::StrCat(
                        "state ", (*plan)->model().StateName(*s),
                        " is not among the session's starts: ", d.status().message())),
                    "state", "STATE_NOT_PLANNED");
  }
  return FreshStart{*std::move(plan), std::move(executor), *std::move(d)};
}

absl::StatusOr<v1::Robot> SessionManager::CreateRobot(
    const std::string& tenant, const v1::CreateRobotRequest& request,
    const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<Session>> found =
      FindSession(tenant, request.session_id());
  if (!found.ok()) return found.status();
  Session& session = **found;
  std::string robot_id =
      request.robot_id().empty() ? RandomId("robot-") : request.robot_id();
  if (!ValidRobotId(robot_id)) {
    return BadField(absl::InvalidArgumentError(
                        "robot ids are 1 to 128 letters, digits, '-', '_' or '.'"),
                    "robot_id", "BAD_ROBOT_ID");
  }
  absl::StatusOr<FreshStart> start =
      StartAt(session, request.state(), request.mode(), stop);
  if (!start.ok()) return start.status();
  const std::shared_ptr<const Plan>& plan = start->plan;
  const planning::Decision& d = start->decision;
  auto robot = std::make_shared<Robot>();
  absl::MutexLock robot_lock(&robot->mu);
  StoredRobot& r = robot->stored;
  r.session_id = session.id;
  r.robot_id = robot_id;
  r.seq = 0;
  r.mode = request.mode();
  r.model_state = d.model_state;
  r.automaton_state = d.automaton_state;
  r.rule = static_cast<int>(d.rule);
  r.aim = d.aim;
  r.improved = d.improved;
  robot->last.set_session_id(session.id);
  robot->last.set_robot_id(robot_id);
  robot->last.set_seq(0);
  *robot->last.mutable_decision() = DecisionToProto(*plan, d);
  r.last_response = EncodeStoredAnswer(robot->last, "");
  robot->executor = std::make_unique<planning::Executor>(std::move(start->executor));
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return SessionNotFound(session.id);
    if (session.robots.count(robot_id) != 0) {
      return BadField(absl::AlreadyExistsError(absl::StrCat("session ", session.id,
                                                            " already has a robot `",
                                                            QuoteExcerpt(robot_id), "`")),
                      "robot_id", "ROBOT_EXISTS");
    }
    if (session.robots.size() >= limits_.max_robots_per_session) {
      return WithReason(absl::ResourceExhaustedError(
                            absl::StrCat("session ", session.id, " holds its limit of ",
                                         limits_.max_robots_per_session, " robots")),
                        "TOO_MANY_ROBOTS");
    }
    if (absl::Status st = store_->CreateRobot(r); !st.ok()) {
      return st.code() == absl::StatusCode::kAlreadyExists  // created by another replica
                 ? BadField(st, "robot_id", "ROBOT_EXISTS")
                 : st;
    }
    session.robots[robot_id] = robot;
  }
  ++robots_total_;
  return RobotProto(session.id, robot_id, 0, r.mode, robot->last.decision());
}

absl::StatusOr<v1::Robot> SessionManager::GetRobot(const std::string& tenant,
                                                   const std::string& session_id,
                                                   const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  return RobotView(**session, robot_id);
}

absl::StatusOr<v1::Robot> SessionManager::RobotView(Session& session,
                                                    const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Robot>> robot = FindRobot(session, robot_id);
  if (!robot.ok()) return robot.status();
  absl::MutexLock lock(&(*robot)->mu);
  if (store_->shared()) {  // another replica may have moved it: the store knows
    if (absl::Status s = RefreshRobot(session, **robot); !s.ok()) return s;
  }
  return RobotProto(session.id, robot_id, (*robot)->stored.seq, (*robot)->stored.mode,
                    (*robot)->last.decision());
}

absl::StatusOr<std::vector<v1::Robot>> SessionManager::ListRobots(
    const std::string& tenant, const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  std::vector<std::string> ids;
  if (store_->shared()) {  // robots added through other replicas too
    absl::StatusOr<std::vector<StoredRobot>> stored = store_->LoadRobotsOf(session_id);
    if (!stored.ok()) return stored.status();
    for (const StoredRobot& r : *stored) ids.push_back(r.robot_id);
  } else {
    absl::MutexLock lock(&(*session)->mu);
    for (const auto& [id, r] : (*session)->robots) ids.push_back(id);
  }
  std::sort(ids.begin(), ids.end());
  std::vector<v1::Robot> out;
  for (const std::string& id : ids) {
    absl::StatusOr<v1::Robot> r = RobotView(**session, id);
    if (r.ok()) out.push_back(*std::move(r));  // skips robots deleted meanwhile
  }
  return out;
}

absl::Status SessionManager::DeleteRobot(const std::string& tenant,
                                         const std::string& session_id,
                                         const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  // Found as GetRobot and Act find it: a robot another replica created is in the store.
  absl::StatusOr<std::shared_ptr<Robot>> robot = FindRobot(**session, robot_id);
  if (!robot.ok()) return robot.status();
  if (absl::Status s = store_->DeleteRobot(session_id, robot_id); !s.ok()) return s;
  absl::MutexLock lock(&(*session)->mu);
  if ((*session)->robots.erase(robot_id) != 0) --robots_total_;
  return absl::OkStatus();
}

absl::Status SessionManager::EnsureExecutor(Session& session, Robot& robot,
                                            const StopFn& stop) {
  if (robot.executor != nullptr) return absl::OkStatus();
  absl::StatusOr<std::shared_ptr<const Plan>> plan = EnsurePlan(session, stop);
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

absl::StatusOr<v1::ActionResponse> SessionManager::Act(
    const std::string& tenant, const v1::GetActionRequest& request, const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<Session>> found =
      FindSession(tenant, request.session_id(), /*confirm=*/request.robot_id().empty());
  if (!found.ok()) return found.status();
  Session& session = **found;
  if (request.robot_id().empty()) {  // stateless: a fresh start at the state
    absl::StatusOr<FreshStart> start =
        StartAt(session, request.state(), request.mode(), stop);
    if (!start.ok()) return start.status();
    v1::ActionResponse out;
    out.set_session_id(session.id);
    *out.mutable_decision() = DecisionToProto(*start->plan, start->decision);
    return out;
  }
  if (request.mode() < 0 || request.mode() > v1::MODE_ALLOW_POSITIVE) {
    return UnknownMode(request.mode(), "mode");
  }

  absl::StatusOr<std::shared_ptr<Robot>> found_robot =
      FindRobot(session, request.robot_id());
  if (!found_robot.ok()) return found_robot.status();
  Robot& robot = **found_robot;
  absl::MutexLock lock(&robot.mu);
  for (int attempt = 0;; ++attempt) {
    absl::StatusOr<v1::ActionResponse> out = ApplyUpdate(session, robot, request, stop);
    // Another replica moved the robot first (shared store): read it again and decide
    // on the fresh state (a replay, a stale or a skipped update, or this step again).
    if (out.ok() || !store_->shared() || attempt == 3 ||
        (out.status().code() != absl::StatusCode::kAborted &&
         out.status().code() != absl::StatusCode::kNotFound)) {
      return out;
    }
    if (absl::Status s = RefreshRobot(session, robot); !s.ok()) return s;
  }
}

std::vector<absl::StatusOr<v1::ActionResponse>> SessionManager::ActBatch(
    const std::string& tenant, const std::vector<v1::GetActionRequest>& requests,
    const StopFn& stop) {
  std::vector<absl::StatusOr<v1::ActionResponse>> out;
  out.reserve(requests.size());
  const absl::Status committed = store_->WriteGroup([&] {
    for (const v1::GetActionRequest& r : requests) out.push_back(Act(tenant, r, stop));
  });
  if (committed.ok()) return out;
  // Nothing of the group is stored: its applied updates fail, and their robots go
  // back to what the store holds.
  for (size_t i = 0; i < out.size(); ++i) {
    if (!out[i].ok() || out[i]->replayed()) continue;
    out[i] = committed;
    absl::StatusOr<std::shared_ptr<Session>> session =
        FindSession(tenant, requests[i].session_id(), /*confirm=*/false);
    if (!session.ok()) continue;
    absl::StatusOr<std::shared_ptr<Robot>> robot =
        FindRobot(**session, requests[i].robot_id());
    if (!robot.ok()) continue;
    absl::MutexLock lock(&(*robot)->mu);
    RefreshRobot(**session, **robot).IgnoreError();
  }
  // Another replica moved or deleted one of the robots: decide the batch again one
  // update at a time, each resolving its own conflict as a single update does
  // (replayed, stale, or applied on the fresh state).
  if (store_->shared() && (committed.code() == absl::StatusCode::kAborted ||
                           committed.code() == absl::StatusCode::kNotFound)) {
    for (size_t i = 0; i < out.size(); ++i) out[i] = Act(tenant, requests[i], stop);
  }
  return out;
}

absl::Status SessionManager::RefreshRobot(Session& session, Robot& robot) {
  absl::StatusOr<StoredRobot> fresh =
      store_->LoadRobot(robot.stored.session_id, robot.stored.robot_id);
  if (!fresh.ok()) {
    if (fresh.status().code() == absl::StatusCode::kNotFound) {  // deleted elsewhere
      absl::MutexLock lock(&session.mu);
      if (session.robots.erase(robot.stored.robot_id) != 0) --robots_total_;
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

absl::StatusOr<v1::ActionResponse> SessionManager::ApplyUpdate(
    Session& session, Robot& robot, const v1::GetActionRequest& request,
    const StopFn& stop) {
  const uint64_t current = robot.stored.seq;
  std::string fingerprint = UpdateFingerprint(request);
  absl::StatusOr<SequenceStep> step = CheckSequence(
      robot.stored.robot_id, current, request.seq(), robot.last_update, fingerprint);
  if (!step.ok()) return step.status();
  if (*step == SequenceStep::kReplay) {  // a retry of the last update: the same answer
    v1::ActionResponse replay = robot.last;
    replay.set_replayed(true);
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
  if (absl::Status s = store_->UpdateRobot(r, current); !s.ok()) {
    return s.code() == absl::StatusCode::kAborted ? WithReason(s, "CONCURRENT_UPDATE")
                                                  : s;
  }
  robot.stored = std::move(r);
  *robot.executor = std::move(stepped);
  robot.last = out;
  robot.last_update = std::move(fingerprint);
  return out;
}

absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>>
SessionManager::SessionAutomaton(const std::string& tenant,
                                 const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  absl::StatusOr<SpecificationCompiler::Compiled> compiled =
      compiler_.Compile((*session)->request.specification(), "specification");
  if (!compiled.ok()) return compiled.status();
  return compiled->automaton;
}

absl::StatusOr<v1::ExportAutomatonResponse> SessionManager::ExportAutomaton(
    const std::string& tenant, const v1::ExportAutomatonRequest& request) {
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> automaton =
      SessionAutomaton(tenant, request.session_id());
  if (!automaton.ok()) return automaton.status();
  const PreferenceAutomaton& a = **automaton;
  v1::ExportAutomatonResponse out;
  preferences::PreferenceFormat format = preferences::PreferenceFormat::kAutomatonDot;
  switch (request.format()) {
    case v1::EXPORT_FORMAT_HOA:  // the outcomes' DFAs: no expansion needed
      for (int i = 0; i < a.order().size(); ++i) {
        out.mutable_content()->append(automata::ToHoa(a.outcome_dfa(i)));
      }
      out.set_media_type("text/x-hoa");
      return out;
    case v1::EXPORT_FORMAT_GRAPH:
      format = preferences::PreferenceFormat::kGraphDot;
      break;
    case v1::EXPORT_FORMAT_JSON:
      format = preferences::PreferenceFormat::kJson;
      break;
    case v1::EXPORT_FORMAT_UNSPECIFIED:
    case v1::EXPORT_FORMAT_DOT:
      break;
    default:
      return BadField(absl::InvalidArgumentError(
                          absl::StrCat("unknown export format ", request.format())),
                      "format", "BAD_FORMAT");
  }
  absl::StatusOr<preferences::PreferenceView> view = preferences::ViewPreference(a);
  if (!view.ok()) return WithReason(view.status(), "AUTOMATON_TOO_LARGE");
  out.set_content(preferences::Render(*view, format));
  out.set_media_type(format == preferences::PreferenceFormat::kJson
                         ? "application/json"
                         : "text/vnd.graphviz");
  return out;
}

absl::StatusOr<v1::CompareOutcomesResponse> SessionManager::CompareOutcomes(
    const std::string& tenant, const v1::CompareOutcomesRequest& request) {
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> automaton =
      SessionAutomaton(tenant, request.session_id());
  if (!automaton.ok()) return automaton.status();
  const preferences::PreferenceOrder& order = (*automaton)->order();
  auto to_set = [&](const google::protobuf::RepeatedPtrField<std::string>& names,
                    absl::string_view field) -> absl::StatusOr<preferences::OutcomeSet> {
    preferences::OutcomeSet set = 0;
    for (int k = 0; k < names.size(); ++k) {
      int found = -1;
      for (int i = 0; i < order.size() && found < 0; ++i) {
        for (const std::string& n : order.outcome(i).names) {
          if (n == names[k]) found = i;
        }
      }
      if (found < 0) {
        return BadField(absl::InvalidArgumentError(absl::StrCat(
                            "`", names[k], "` is not an outcome of the specification")),
                        absl::StrCat(field, "[", k, "]"), "UNKNOWN_OUTCOME");
      }
      set |= preferences::OutcomeSet{1} << found;
    }
    return set;
  };
  absl::StatusOr<preferences::OutcomeSet> a = to_set(request.a(), "a");
  if (!a.ok()) return a.status();
  absl::StatusOr<preferences::OutcomeSet> b = to_set(request.b(), "b");
  if (!b.ok()) return b.status();
  v1::CompareOutcomesResponse out;
  switch (order.Compare(*a, *b)) {
    case preferences::Verdict::kBetter:
      out.set_verdict(v1::VERDICT_BETTER);
      break;
    case preferences::Verdict::kWorse:
      out.set_verdict(v1::VERDICT_WORSE);
      break;
    case preferences::Verdict::kIndifferent:
      out.set_verdict(v1::VERDICT_INDIFFERENT);
      break;
    case preferences::Verdict::kIncomparable:
      out.set_verdict(v1::VERDICT_INCOMPARABLE);
      break;
  }
  for (int i = 0; i < order.size(); ++i) {
    if (((order.MostPreferred(*a) >> i) & 1) != 0)
      out.add_most_preferred_a(order.outcome(i).Label());
    if (((order.MostPreferred(*b) >> i) & 1) != 0)
      out.add_most_preferred_b(order.outcome(i).Label());
  }
  return out;
}

v1::ServerStatus SessionManager::Status() {
  v1::ServerStatus out;
  out.set_sessions(num_sessions());
  out.set_robots(robots_total_);
  auto fill = [](const CacheCounts& c, v1::CacheStats* s) {
    s->set_entries(c.entries);
    s->set_hits(c.hits);
    s->set_misses(c.misses);
    s->set_evictions(c.evictions);
    s->set_bytes(c.bytes);
    s->set_capacity_bytes(c.capacity_bytes);
  };
  fill(compiler_.Counts(), out.mutable_automaton_cache());
  fill(solver_.Counts(), out.mutable_plan_cache());
  out.set_blobs(store_->CountBlobs().value_or(0));
  return out;
}

}  // namespace opportune::server
