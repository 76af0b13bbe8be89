// The sessions and robots this process holds, and how they are found: in memory, or
// (with a shared store, SessionStore::shared) in the store, where other replicas
// create, move and delete them. Sessions and robots are loaded from the store in one
// way only (SessionFromStore, RobotFromStore): at start, adopted, or listed.
//
// Thread-safe; see session_state.h for the lock order.
#ifndef OPPORTUNE_SERVER_SESSION_REGISTRY_H_
#define OPPORTUNE_SERVER_SESSION_REGISTRY_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "server/session_state.h"
#include "server/session_store.h"

namespace opportune::server {

class SessionRegistry {
 public:
  explicit SessionRegistry(SessionStore& store) : store_(store) {}

  // Loads every stored session with its robots (their plans are solved on first use).
  absl::Status LoadAll() ABSL_LOCKS_EXCLUDED(mu_);

  // A place for one more session, held until the session is added or the creation
  // fails: concurrent creations cannot pass `max_sessions` between checking and
  // adding (TOO_MANY_SESSIONS).
  class Reservation {
   public:
    explicit Reservation(SessionRegistry* registry) : registry_(registry) {}
    Reservation(Reservation&& other) noexcept
        : registry_(std::exchange(other.registry_, nullptr)) {}
    Reservation& operator=(Reservation&&) = delete;
    ~Reservation() {
      if (registry_ != nullptr) registry_->Release();
    }

   private:
    SessionRegistry* registry_;
  };
  absl::StatusOr<Reservation> Reserve(uint64_t max_sessions) ABSL_LOCKS_EXCLUDED(mu_);

  void Add(std::shared_ptr<SessionState> session) ABSL_LOCKS_EXCLUDED(mu_);
  // Another tenant's session is reported exactly like a missing one (SESSION_NOT_FOUND).
  // With a shared store, a session another replica created is adopted, and `confirm`
  // also asks the store whether a held session still exists (another replica may have
  // deleted it) and forgets it if not. Robot updates skip that round trip: their
  // compare-and-set finds deleted robots anyway.
  absl::StatusOr<std::shared_ptr<SessionState>> Find(const std::string& tenant,
                                                     const std::string& id,
                                                     bool confirm = true)
      ABSL_LOCKS_EXCLUDED(mu_);
  // The tenant's sessions by id; with a shared store, as the store lists them
  // (sessions of other replicas loaded but not adopted, those deleted elsewhere
  // forgotten).
  absl::StatusOr<std::vector<std::shared_ptr<SessionState>>> List(
      const std::string& tenant) ABSL_LOCKS_EXCLUDED(mu_);
  // Drops a session from memory (deleted here or, with a shared store, elsewhere).
  void Forget(SessionState& session) ABSL_LOCKS_EXCLUDED(mu_, session.mu);

  // ROBOT_NOT_FOUND unless the session holds it or (shared store) the store does.
  absl::StatusOr<std::shared_ptr<RobotState>> FindRobot(SessionState& session,
                                                        const std::string& robot_id)
      ABSL_LOCKS_EXCLUDED(session.mu);
  // Stores a new robot and adds it to its session: SESSION_NOT_FOUND if the session
  // was deleted meanwhile, ROBOT_EXISTS (here or on another replica),
  // TOO_MANY_ROBOTS beyond `max_robots`. The robot is not shared yet.
  absl::Status AddRobot(SessionState& session, std::shared_ptr<RobotState> robot,
                        size_t max_robots) ABSL_LOCKS_EXCLUDED(session.mu);
  // Drops a robot from its session's memory (deleted here or elsewhere).
  void DropRobot(SessionState& session, const std::string& robot_id)
      ABSL_LOCKS_EXCLUDED(session.mu);

  uint64_t num_sessions() const ABSL_LOCKS_EXCLUDED(mu_);
  uint64_t num_robots() const { return robots_; }

  // A stored session with its stored robots, in memory (no plan or executors yet).
  static absl::StatusOr<std::shared_ptr<SessionState>> SessionFromStore(
      StoredSession stored, std::vector<StoredRobot> robots);
  static absl::StatusOr<std::shared_ptr<RobotState>> RobotFromStore(StoredRobot stored);

 private:
  void Release() ABSL_LOCKS_EXCLUDED(mu_);
  // A session another replica created, loaded from the (shared) store.
  absl::StatusOr<std::shared_ptr<SessionState>> Adopt(const std::string& id)
      ABSL_LOCKS_EXCLUDED(mu_);

  SessionStore& store_;
  mutable absl::Mutex mu_;
  absl::flat_hash_map<std::string, std::shared_ptr<SessionState>> sessions_
      ABSL_GUARDED_BY(mu_);
  uint64_t reserved_ ABSL_GUARDED_BY(mu_) = 0;  // sessions being created
  std::atomic<uint64_t> robots_{0};
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_REGISTRY_H_
