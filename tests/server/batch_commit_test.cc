// SessionManager::ActBatch against a store whose group commit fails: every update the
// group carried answers with the commit's error, and the robots are as before the
// batch (in memory too), so the same updates succeed once the store recovers.
#include <atomic>

#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "server/session_store.h"
#include "tests/server/forwarding_store.h"
#include "tests/server/server_process.h"
#include "tests/support/never_stop.h"

namespace opportune::server {
namespace {

// A memory store whose batch commits fail, while `fail` is set, as a broken commit
// would: nothing stored.
class FlakyCommitStore : public testing::ForwardingStore {
 public:
  std::atomic<bool> fail{false};

  absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) override {
    if (fail) return absl::InternalError("session store: disk I/O error (injected)");
    return ForwardingStore::UpdateRobots(writes);
  }
};

using testing::NeverStop;

TEST(BatchCommitTest, AFailedGroupCommitUndoesTheWholeBatch) {
  auto owned = std::make_unique<FlakyCommitStore>();
  FlakyCommitStore* store = owned.get();
  Metrics metrics;
  auto manager =
      SessionManager::Create(std::move(owned), ServerLimits(), &metrics).value();
  const v1::Session session =
      manager
          ->CreateSession("t", testing::RunningExampleRequest("po2.pref"), nullptr,
                          NeverStop)
          .value();
  for (const char* id : {"r1", "r2"}) {
    v1::CreateRobotRequest create;
    create.set_session_id(session.id());
    create.set_robot_id(id);
    create.set_state("x=2,y=1,battery=4");
    ASSERT_TRUE(manager->CreateRobot("t", create, NeverStop).ok());
  }
  auto update = [&](const std::string& robot, uint64_t seq, const std::string& state) {
    v1::GetActionRequest r;
    r.set_session_id(session.id());
    r.set_robot_id(robot);
    r.set_seq(seq);
    r.set_state(state);
    r.set_action("west");
    return r;
  };
  const std::vector<v1::GetActionRequest> batch = {
      update("r1", 1, "x=1,y=1,battery=3"), update("r2", 1, "x=1,y=1,battery=3"),
      update("r1", 2, "x=0,y=1,battery=2"), update("r2", 5, "x=0,y=1,battery=2")};

  store->fail = true;
  std::vector<absl::StatusOr<v1::ActionResponse>> failed =
      manager->ActBatch("t", batch, NeverStop);
  ASSERT_EQ(failed.size(), 4u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(failed[size_t(i)].status().code(), absl::StatusCode::kInternal) << i;
  }
  // A refusal after an update of its robot in the batch was decided on what is not
  // stored: it fails with the commit too.
  EXPECT_EQ(failed[3].status().code(), absl::StatusCode::kInternal);
  for (const char* id : {"r1", "r2"}) {
    EXPECT_EQ(manager->GetRobot("t", session.id(), id)->seq(), 0u) << id;
    EXPECT_EQ(manager->GetRobot("t", session.id(), id)->decision().state(),
              "(x=2,y=1,battery=4)");
  }

  store->fail = false;
  std::vector<absl::StatusOr<v1::ActionResponse>> retried =
      manager->ActBatch("t", batch, NeverStop);
  ASSERT_EQ(retried.size(), 4u);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(retried[size_t(i)].ok()) << i << ": " << retried[size_t(i)].status();
    EXPECT_FALSE(retried[size_t(i)]->replayed());
  }
  EXPECT_EQ(retried[2]->decision().state(), "(x=0,y=1,battery=2)");
  EXPECT_EQ(manager->GetRobot("t", session.id(), "r1")->seq(), 2u);
  EXPECT_EQ(store->LoadRobot(session.id(), "r1")->seq, 2u);
  EXPECT_EQ(store->LoadRobot(session.id(), "r2")->seq, 1u);
}

}  // namespace
}  // namespace opportune::server
