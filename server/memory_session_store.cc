// The store of a server that keeps nothing across restarts (tests, throwaway runs).
#include <map>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "server/session_store.h"

namespace opportune::server {
namespace {

class MemorySessionStore : public SessionStore {
 public:
  absl::Status PutBlob(absl::string_view sha256, absl::string_view data) override {
    absl::MutexLock lock(&mu_);
    blobs_.emplace(std::string(sha256), std::string(data));
    return absl::OkStatus();
  }
  absl::StatusOr<bool> HasBlob(absl::string_view sha256) override {
    absl::MutexLock lock(&mu_);
    return blobs_.contains(std::string(sha256));
  }
  absl::StatusOr<std::string> GetBlob(absl::string_view sha256) override {
    absl::MutexLock lock(&mu_);
    auto it = blobs_.find(std::string(sha256));
    if (it == blobs_.end()) {
      return absl::NotFoundError(absl::StrCat("no blob with sha256 ", sha256));
    }
    return it->second;
  }
  absl::StatusOr<uint64_t> CountBlobs() override {
    absl::MutexLock lock(&mu_);
    return blobs_.size();
  }
  absl::Status PutSession(const StoredSession& session) override {
    absl::MutexLock lock(&mu_);
    sessions_[session.id] = session;
    return absl::OkStatus();
  }
  absl::Status DeleteSession(absl::string_view id) override {
    absl::MutexLock lock(&mu_);
    sessions_.erase(std::string(id));
    for (auto it = robots_.begin(); it != robots_.end();) {
      it = it->first.first == id ? robots_.erase(it) : std::next(it);
    }
    return absl::OkStatus();
  }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override {
    absl::MutexLock lock(&mu_);
    std::vector<StoredSession> out;
    for (const auto& [id, s] : sessions_) out.push_back(s);
    return out;
  }
  absl::StatusOr<StoredSession> LoadSession(absl::string_view id) override {
    absl::MutexLock lock(&mu_);
    auto it = sessions_.find(std::string(id));
    if (it == sessions_.end())
      return absl::NotFoundError(absl::StrCat("no session ", id));
    return it->second;
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) override {
    absl::MutexLock lock(&mu_);
    std::vector<StoredRobot> out;
    for (const auto& [key, r] : robots_) {
      if (key.first == session_id) out.push_back(r);
    }
    return out;
  }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                        absl::string_view robot_id) override {
    absl::MutexLock lock(&mu_);
    auto it = robots_.find(Key(session_id, robot_id));
    if (it == robots_.end())
      return absl::NotFoundError(absl::StrCat("no robot ", robot_id));
    return it->second;
  }
  absl::Status CreateRobot(const StoredRobot& robot) override {
    absl::MutexLock lock(&mu_);
    if (!sessions_.contains(robot.session_id)) {
      return absl::NotFoundError(absl::StrCat("session ", robot.session_id, " is gone"));
    }
    auto [it, inserted] = robots_.emplace(Key(robot.session_id, robot.robot_id), robot);
    if (!inserted && it->second.incarnation != robot.incarnation) {
      return absl::AlreadyExistsError(absl::StrCat("robot ", robot.robot_id, " exists"));
    }
    return absl::OkStatus();
  }
  absl::Status UpdateRobot(const StoredRobot& robot, uint64_t expected_seq) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckWrite(robot, expected_seq); !s.ok()) return s;
    robots_[Key(robot.session_id, robot.robot_id)] = robot;
    return absl::OkStatus();
  }
  absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) override {
    absl::MutexLock lock(&mu_);
    for (const RobotWrite& w : writes) {
      if (absl::Status s = CheckWrite(w.robot, w.expected_seq); !s.ok()) return s;
    }
    for (const RobotWrite& w : writes) {
      robots_[Key(w.robot.session_id, w.robot.robot_id)] = w.robot;
    }
    return absl::OkStatus();
  }
  absl::Status DeleteRobot(absl::string_view session_id,
                           absl::string_view robot_id) override {
    absl::MutexLock lock(&mu_);
    robots_.erase(Key(session_id, robot_id));
    return absl::OkStatus();
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobots() override {
    absl::MutexLock lock(&mu_);
    std::vector<StoredRobot> out;
    for (const auto& [key, r] : robots_) out.push_back(r);
    return out;
  }

 private:
  using RobotKey = std::pair<std::string, std::string>;
  static RobotKey Key(absl::string_view s, absl::string_view r) {
    return {std::string(s), std::string(r)};
  }

  // The compare-and-set of a robot write.
  absl::Status CheckWrite(const StoredRobot& robot, uint64_t expected_seq)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    auto it = robots_.find(Key(robot.session_id, robot.robot_id));
    if (it == robots_.end()) {
      return absl::NotFoundError(absl::StrCat("robot ", robot.robot_id, " is gone"));
    }
    if (it->second.incarnation != robot.incarnation) {
      return absl::AbortedError(
          absl::StrCat("robot ", robot.robot_id, " was deleted and created again"));
    }
    if (it->second.seq != expected_seq) {
      return absl::AbortedError(absl::StrCat("robot ", robot.robot_id, " is at seq ",
                                             it->second.seq, ", not ", expected_seq));
    }
    return absl::OkStatus();
  }

  absl::Mutex mu_;
  std::map<std::string, std::string> blobs_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, StoredSession> sessions_ ABSL_GUARDED_BY(mu_);
  std::map<RobotKey, StoredRobot> robots_ ABSL_GUARDED_BY(mu_);
};

}  // namespace

std::unique_ptr<SessionStore> NewMemorySessionStore() {
  return std::make_unique<MemorySessionStore>();
}

}  // namespace opportune::server
