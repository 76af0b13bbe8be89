// A SessionStore that forwards every call to a memory store: tests derive from it and
// override the calls they break or watch (a failing write, a shared store's flag, a
// deferred commit).
#ifndef OPPORTUNE_TESTS_SERVER_FORWARDING_STORE_H_
#define OPPORTUNE_TESTS_SERVER_FORWARDING_STORE_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "server/session_store.h"

namespace opportune::testing {

class ForwardingStore : public server::SessionStore {
 public:
  using StoredRobot = server::StoredRobot;
  using StoredSession = server::StoredSession;

  absl::Status PutBlob(absl::string_view sha, absl::string_view data) override {
    return inner_->PutBlob(sha, data);
  }
  absl::StatusOr<bool> HasBlob(absl::string_view sha) override {
    return inner_->HasBlob(sha);
  }
  absl::StatusOr<std::string> GetBlob(absl::string_view sha) override {
    return inner_->GetBlob(sha);
  }
  absl::StatusOr<uint64_t> CountBlobs() override { return inner_->CountBlobs(); }
  absl::Status PutSession(const StoredSession& s) override {
    return inner_->PutSession(s);
  }
  absl::Status DeleteSession(absl::string_view id) override {
    return inner_->DeleteSession(id);
  }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override {
    return inner_->LoadSessions();
  }
  absl::StatusOr<StoredSession> LoadSession(absl::string_view id) override {
    return inner_->LoadSession(id);
  }
  absl::Status CreateRobot(const StoredRobot& r) override {
    return inner_->CreateRobot(r);
  }
  absl::Status UpdateRobot(const StoredRobot& r, uint64_t expected_seq) override {
    return inner_->UpdateRobot(r, expected_seq);
  }
  absl::Status UpdateRobots(const std::vector<server::RobotWrite>& writes) override {
    return inner_->UpdateRobots(writes);
  }
  absl::Status DeleteRobot(absl::string_view session_id,
                           absl::string_view robot_id) override {
    return inner_->DeleteRobot(session_id, robot_id);
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobots() override {
    return inner_->LoadRobots();
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) override {
    return inner_->LoadRobotsOf(session_id);
  }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                        absl::string_view robot_id) override {
    return inner_->LoadRobot(session_id, robot_id);
  }
  absl::StatusOr<std::vector<std::string>> LoadRobotIdsOf(
      absl::string_view session_id) override {
    return inner_->LoadRobotIdsOf(session_id);
  }
  bool shared() const override { return inner_->shared(); }
  absl::Status Check() override { return inner_->Check(); }

  ForwardingStore() : owned_(server::NewMemorySessionStore()), inner_(owned_.get()) {}
  // Forwards to a store owned elsewhere (replicas sharing one store).
  explicit ForwardingStore(server::SessionStore* inner) : inner_(inner) {}

 protected:
  server::SessionStore& inner() { return *inner_; }

 private:
  std::unique_ptr<server::SessionStore> owned_;
  server::SessionStore* inner_;
};

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_FORWARDING_STORE_H_
