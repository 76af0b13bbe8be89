#include "server/session_registry.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/service_errors.h"
#include "server/stored_answer.h"

namespace opportune::server {

absl::Status SessionRegistry::LoadAll() {
  absl::StatusOr<std::vector<StoredSession>> sessions = store_.LoadSessions();
  if (!sessions.ok()) return sessions.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = store_.LoadRobots();
  if (!robots.ok()) return robots.status();
  absl::flat_hash_map<std::string, std::vector<StoredRobot>> robots_of;
  for (StoredRobot& r : *robots) robots_of[r.session_id].push_back(std::move(r));
  for (StoredSession& s : *sessions) {
    std::vector<StoredRobot> its = std::move(robots_of[s.id]);
    robots_ += its.size();  // robots of deleted sessions are not loaded
    absl::StatusOr<std::shared_ptr<SessionState>> session =
        SessionFromStore(std::move(s), std::move(its));
    if (!session.ok()) return session.status();
    Add(*std::move(session));
  }
  return absl::OkStatus();
}

void SessionRegistry::Add(std::shared_ptr<SessionState> session) {
  absl::MutexLock lock(&mu_);
  const std::string id = session->id;
  sessions_[id] = std::move(session);
}

absl::StatusOr<std::shared_ptr<SessionState>> SessionRegistry::SessionFromStore(
    StoredSession stored, std::vector<StoredRobot> robots) {
  auto session = std::make_shared<SessionState>();
  session->id = std::move(stored.id);
  session->tenant = std::move(stored.tenant);
  session->created_unix_ms = stored.created_unix_ms;
  if (!session->request.ParseFromString(stored.request)) {
    return absl::DataLossError(
        absl::StrCat("stored session ", QuoteExcerpt(session->id), " is unreadable"));
  }
  // Robots are built before the session is locked: the lock order is robot, then
  // session (AddRobot, RobotUpdates::Refresh), never the other way round.
  std::vector<std::pair<std::string, std::shared_ptr<RobotState>>> loaded;
  for (StoredRobot& r : robots) {
    std::string id = r.robot_id;
    absl::StatusOr<std::shared_ptr<RobotState>> robot = RobotFromStore(std::move(r));
    if (!robot.ok()) return robot.status();
    loaded.emplace_back(std::move(id), *std::move(robot));
  }
  absl::MutexLock lock(&session->mu);
  for (auto& [id, robot] : loaded) session->robots[id] = std::move(robot);
  return session;
}

absl::StatusOr<std::shared_ptr<RobotState>> SessionRegistry::RobotFromStore(
    StoredRobot stored) {
  auto robot = std::make_shared<RobotState>();  // not shared yet
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(stored.last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(stored.robot_id), " is unreadable"));
  }
  robot->record.last = std::move(last->response);
  robot->record.last_update = std::move(last->update);
  robot->record.stored = std::move(stored);
  return robot;
}

absl::StatusOr<std::shared_ptr<SessionState>> SessionRegistry::Find(
    const std::string& tenant, const std::string& id, bool confirm) {
  std::shared_ptr<SessionState> found;
  {
    absl::ReaderMutexLock lock(&mu_);
    auto it = sessions_.find(id);
    if (it != sessions_.end()) found = it->second;
  }
  if (found != nullptr && confirm && store_.shared() && found->tenant == tenant) {
    absl::StatusOr<StoredSession> stored = store_.LoadSession(id);
    if (!stored.ok()) {
      if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
      Forget(*found);  // deleted through another replica
      return SessionNotFound(id);
    }
  }
  if (found == nullptr && store_.shared()) {
    absl::StatusOr<std::shared_ptr<SessionState>> adopted = Adopt(id);
    if (!adopted.ok() && adopted.status().code() != absl::StatusCode::kNotFound) {
      return adopted.status();
    }
    if (adopted.ok()) found = *adopted;
  }
  if (found == nullptr || found->tenant != tenant) return SessionNotFound(id);
  return found;
}

absl::StatusOr<std::shared_ptr<SessionState>> SessionRegistry::Adopt(
    const std::string& id) {
  absl::StatusOr<StoredSession> stored = store_.LoadSession(id);
  if (!stored.ok()) return stored.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = store_.LoadRobotsOf(id);
  if (!robots.ok()) return robots.status();
  absl::StatusOr<std::shared_ptr<SessionState>> adopted =
      SessionFromStore(*std::move(stored), *std::move(robots));
  if (!adopted.ok()) return adopted.status();
  std::shared_ptr<SessionState> session = *std::move(adopted);
  absl::MutexLock lock(&mu_);
  auto [it, inserted] = sessions_.try_emplace(id, session);
  if (inserted) {
    absl::MutexLock session_lock(&session->mu);
    robots_ += session->robots.size();
  }
  return it->second;  // another thread may have adopted it first
}

absl::StatusOr<std::vector<std::shared_ptr<SessionState>>> SessionRegistry::List(
    const std::string& tenant) {
  std::vector<std::shared_ptr<SessionState>> mine;
  {
    absl::ReaderMutexLock lock(&mu_);
    for (const auto& [id, s] : sessions_) {
      if (s->tenant == tenant) mine.push_back(s);
    }
  }
  if (store_.shared()) {
    // The store is the truth: sessions created through other replicas are listed
    // (as stored: not solved here), those deleted elsewhere are forgotten.
    absl::StatusOr<std::vector<StoredSession>> stored = store_.LoadSessions();
    if (!stored.ok()) return stored.status();
    absl::flat_hash_map<std::string, std::shared_ptr<SessionState>> held;
    for (std::shared_ptr<SessionState>& s : mine) held[s->id] = std::move(s);
    mine.clear();
    for (StoredSession& st : *stored) {
      if (st.tenant != tenant) continue;
      auto it = held.find(st.id);
      if (it != held.end()) {
        mine.push_back(std::move(it->second));
        held.erase(it);
        continue;
      }
      absl::StatusOr<std::vector<StoredRobot>> robots = store_.LoadRobotsOf(st.id);
      if (!robots.ok()) return robots.status();
      absl::StatusOr<std::shared_ptr<SessionState>> other =
          SessionFromStore(std::move(st), *std::move(robots));
      if (!other.ok()) return other.status();
      mine.push_back(*std::move(other));  // described, not adopted
    }
    for (auto& [id, gone] : held) Forget(*gone);
  }
  std::sort(mine.begin(), mine.end(),
            [](const auto& a, const auto& b) { return a->id < b->id; });
  return mine;
}

void SessionRegistry::Forget(SessionState& session) {
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return;
    session.deleted = true;
    // Counted robots leave with their session, once: a deleted session holds none, so
    // a later DropRobot or FindRobot on it changes no count.
    robots_ -= session.robots.size();
    session.robots.clear();
  }
  absl::MutexLock lock(&mu_);
  sessions_.erase(session.id);
}

absl::StatusOr<SessionRegistry::Reservation> SessionRegistry::Reserve(
    uint64_t max_sessions) {
  absl::MutexLock lock(&mu_);
  if (sessions_.size() + reserved_ >= max_sessions) {
    return rpc::WithReason(
        absl::ResourceExhaustedError(absl::StrCat(
            "this server holds its limit of ", max_sessions, " sessions",
            reserved_ > 0 ? absl::StrCat(" (", reserved_, " being created)") : "",
            "; delete some first")),
        "TOO_MANY_SESSIONS");
  }
  ++reserved_;
  return Reservation(this);
}

void SessionRegistry::Release() {
  absl::MutexLock lock(&mu_);
  --reserved_;
}

uint64_t SessionRegistry::num_sessions() const {
  absl::ReaderMutexLock lock(&mu_);
  return sessions_.size();
}

absl::StatusOr<std::shared_ptr<RobotState>> SessionRegistry::FindRobot(
    SessionState& session, const std::string& robot_id) {
  {
    absl::MutexLock lock(&session.mu);
    auto it = session.robots.find(robot_id);
    if (it != session.robots.end()) return it->second;
  }
  if (store_.shared()) {  // created through another replica?
    absl::StatusOr<StoredRobot> stored = store_.LoadRobot(session.id, robot_id);
    if (stored.ok()) {
      absl::StatusOr<std::shared_ptr<RobotState>> robot =
          RobotFromStore(*std::move(stored));
      if (!robot.ok()) return robot.status();
      absl::MutexLock lock(&session.mu);
      if (session.deleted) return SessionNotFound(session.id);
      auto [it, inserted] = session.robots.try_emplace(robot_id, *robot);
      if (inserted) ++robots_;
      return it->second;
    }
    if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
  }
  return RobotNotFound(session.id, robot_id);
}

absl::Status SessionRegistry::AddRobot(SessionState& session,
                                       std::shared_ptr<RobotState> robot,
                                       size_t max_robots) {
  const std::string robot_id = robot->record.stored.robot_id;
  auto exists = [&] {
    return BadField(absl::AlreadyExistsError(absl::StrCat("session ", session.id,
                                                          " already has a robot `",
                                                          QuoteExcerpt(robot_id), "`")),
                    "robot_id", "ROBOT_EXISTS");
  };
  // The place is taken under the session's lock, the store written without it: the
  // session's other calls do not wait on the store's round trip (a stalled Redis).
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return SessionNotFound(session.id);
    if (session.robots.count(robot_id) != 0 || session.creating.count(robot_id) != 0) {
      return exists();
    }
    if (session.robots.size() + session.creating.size() >= max_robots) {
      return rpc::WithReason(
          absl::ResourceExhaustedError(absl::StrCat(
              "session ", session.id, " holds its limit of ", max_robots, " robots")),
          "TOO_MANY_ROBOTS");
    }
    session.creating.insert(robot_id);
  }
  absl::Status stored = store_.CreateRobot(robot->record.stored);
  std::shared_ptr<RobotState> known;  // stored, but not by this creation
  if (stored.code() == absl::StatusCode::kAlreadyExists) {
    // Created by another replica, or by an earlier attempt whose reply was lost: held
    // from now on, as the store has it.
    absl::StatusOr<StoredRobot> there = store_.LoadRobot(session.id, robot_id);
    if (there.ok()) {
      absl::StatusOr<std::shared_ptr<RobotState>> r = RobotFromStore(*std::move(there));
      if (r.ok()) known = *std::move(r);
    }
  }
  absl::MutexLock lock(&session.mu);
  session.creating.erase(robot_id);
  if (session.deleted || stored.code() == absl::StatusCode::kNotFound) {
    return SessionNotFound(session.id);  // deleted meanwhile (here or elsewhere)
  }
  if (!stored.ok() && known == nullptr) {
    return stored.code() == absl::StatusCode::kAlreadyExists ? exists() : stored;
  }
  auto [it, inserted] = session.robots.try_emplace(robot_id, stored.ok() ? robot : known);
  if (inserted) ++robots_;
  return stored.ok() ? absl::OkStatus() : exists();
}

void SessionRegistry::DropRobot(SessionState& session, const std::string& robot_id) {
  absl::MutexLock lock(&session.mu);
  if (session.robots.erase(robot_id) != 0) --robots_;
}

}  // namespace opportune::server
