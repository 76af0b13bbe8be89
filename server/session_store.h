// Where sessions survive restarts: the inputs of every session (the creation request,
// with uploaded files by hash), its robots with their sequence numbers and last
// answers, and the uploaded blobs. Automata and solutions are not stored; they are
// rebuilt from the inputs on demand.
//
// Every write is durable when it returns (the service answers only after it), and
// robot updates are compare-and-set on the robot's incarnation and sequence number, so
// two writers (threads or replicas sharing a store) can never both apply update n, and
// no writer applies an update to a robot deleted and created again under the same id.
//
// Errors say what a client can do: UNAVAILABLE when the store cannot be reached or is
// not the one opened (retry later), RESOURCE_EXHAUSTED when it is full, DATA_LOSS
// when what it holds is unreadable; each with the store's own words, bounded.
#ifndef OPPORTUNE_SERVER_SESSION_STORE_H_
#define OPPORTUNE_SERVER_SESSION_STORE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

struct StoredSession {
  std::string id;
  std::string tenant;
  int64_t created_unix_ms = 0;
  std::string request;  // a serialized opportune.v1.CreateSessionRequest
};

struct StoredRobot {
  std::string session_id;
  std::string robot_id;
  // Drawn at random when the robot is created, never changed: a robot deleted and
  // created again under the same id is another incarnation (0: stored before
  // incarnations existed).
  uint64_t incarnation = 0;
  uint64_t seq = 0;
  int mode = 0;  // opportune.v1.Mode
  // The executor's state after the last decision (planning::Executor::Restore).
  uint32_t model_state = 0;
  uint32_t automaton_state = 0;
  int rule = 0;  // planning::Rule
  int aim = -1;
  bool improved = false;
  std::string last_response;  // a serialized opportune.v1.ActionResponse
};

// One robot's next stored state, written if the store still holds the robot's
// incarnation at `expected_seq`.
struct RobotWrite {
  StoredRobot robot;
  uint64_t expected_seq = 0;
};

class SessionStore {
 public:
  virtual ~SessionStore() = default;

  virtual absl::Status PutBlob(absl::string_view sha256, absl::string_view data) = 0;
  virtual absl::StatusOr<bool> HasBlob(absl::string_view sha256) = 0;
  virtual absl::StatusOr<std::string> GetBlob(absl::string_view sha256) = 0;  // NOT_FOUND
  virtual absl::StatusOr<uint64_t> CountBlobs() = 0;

  virtual absl::Status PutSession(const StoredSession& session) = 0;
  // Deletes the session and its robots.
  virtual absl::Status DeleteSession(absl::string_view id) = 0;
  virtual absl::StatusOr<std::vector<StoredSession>> LoadSessions() = 0;
  // One session, or NOT_FOUND: how a replica adopts a session another one created.
  virtual absl::StatusOr<StoredSession> LoadSession(absl::string_view id) = 0;

  // ALREADY_EXISTS if the robot exists in another incarnation (the same incarnation
  // is this creation stored by an earlier attempt: OK), NOT_FOUND if the session is
  // gone.
  virtual absl::Status CreateRobot(const StoredRobot& robot) = 0;
  // Writes the robot if the store holds it in the same incarnation at `expected_seq`;
  // ABORTED otherwise (another writer applied that update first, or the robot was
  // created again), NOT_FOUND if it was deleted.
  virtual absl::Status UpdateRobot(const StoredRobot& robot, uint64_t expected_seq) = 0;
  // UpdateRobot for several robots (each at most once), all or nothing, in one commit:
  // on the first failed compare-and-set nothing is written and that error (naming the
  // robot) is returned.
  virtual absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) = 0;
  virtual absl::Status DeleteRobot(absl::string_view session_id,
                                   absl::string_view robot_id) = 0;
  virtual absl::StatusOr<std::vector<StoredRobot>> LoadRobots() = 0;
  // The robots of one session, ordered by id.
  virtual absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) = 0;
  // One robot as stored now, or NOT_FOUND (after a lost compare-and-set).
  virtual absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                                absl::string_view robot_id) = 0;
  // The ids of one session's robots, in any order: what a page of ListRobots reads
  // before it loads the page's robots. The default loads every robot (LoadRobotsOf).
  virtual absl::StatusOr<std::vector<std::string>> LoadRobotIdsOf(
      absl::string_view session_id);
  // Whether other processes may write this store too (sessions can appear, change and
  // vanish behind this process's back).
  virtual bool shared() const { return false; }

  // OK while the store is the one opened and writable; UNAVAILABLE once it is not
  // (a SQLite file deleted or replaced under the server). Cheap: health checks ask.
  virtual absl::Status Check() { return absl::OkStatus(); }
};

std::unique_ptr<SessionStore> NewMemorySessionStore();
absl::StatusOr<std::unique_ptr<SessionStore>> OpenSqliteSessionStore(
    const std::string& path);

// "redis://HOST:PORT[/DB]": shared by replicas (server/redis_session_store.cc).
absl::StatusOr<std::unique_ptr<SessionStore>> OpenRedisSessionStore(
    absl::string_view url);

// "sqlite:PATH" (one file, WAL journal), "redis://HOST:PORT[/DB]" (shared by replicas)
// or "memory" (nothing survives a restart).
absl::StatusOr<std::unique_ptr<SessionStore>> OpenSessionStore(absl::string_view url);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_STORE_H_
