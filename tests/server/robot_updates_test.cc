// The session registry and robot updates alone, without gRPC or a server process: the
// sequence state machine of an update against an executor run as the oracle, a store
// write that fails, and two replicas on one shared store moving, replaying and
// deleting the same robot.
#include "server/robot_updates.h"

#include <memory>
#include <random>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "server/plan_solver.h"
#include "server/session_registry.h"
#include "server/session_state.h"
#include "server/session_store.h"
#include "server/specification_compiler.h"
#include "tests/server/forwarding_store.h"
#include "tests/server/robot_fixtures.h"
#include "tests/server/server_process.h"
#include "tests/support/never_stop.h"

namespace opportune::server {
namespace {

using testing::NeverStop;

// A store to share between "replicas" in one process: shared() as Redis is, and
// writes of robots that can be made to fail.
class TestStore : public testing::ForwardingStore {
 public:
  explicit TestStore(bool shared) : shared_(shared) {}
  bool fail_updates = false;

  absl::Status UpdateRobot(const StoredRobot& r, uint64_t expected_seq) override {
    if (fail_updates) return absl::UnavailableError("the disk is gone");
    return ForwardingStore::UpdateRobot(r, expected_seq);
  }
  bool shared() const override { return shared_; }

 private:
  bool shared_;
};

TEST(RobotUpdatesTest, UpdatesApplyReplayOrAreRefusedAndRefusalsChangeNothing) {
  TestStore store(/*shared=*/false);
  const std::shared_ptr<const planning::Plan> plan = SolvedPlan(store);
  Replica replica(store, plan);
  std::shared_ptr<SessionState> session = NewSession(store, "s-1", "t");
  replica.registry.Add(session);
  ASSERT_TRUE(
      replica.updates.Create(*session, StartAt(kStart), "r1", 10, NeverStop).ok());
  planning::Executor oracle(plan, planning::Mode::kAlmostSureOnly);
  planning::Decision d =
      oracle.Start(mdp::ParseState(plan->model(), kStart).value()).value();
  std::mt19937_64 rng{7};
  for (uint64_t seq = 1; seq <= 40; ++seq) {
    SCOPED_TRACE(absl::StrCat("seq ", seq));
    const Move move = DrawMove(*plan, d, rng);
    const v1::GetActionRequest u = Update("s-1", "r1", seq, move.state, move.action);
    // Refused before it is applied: a skipped number, an unknown state.
    EXPECT_EQ(
        rpc::ReasonOf(replica.updates
                          .Act(*session,
                               Update("s-1", "r1", seq + 1, move.state, move.action),
                               NeverStop)
                          .status()),
        "SKIPPED_SEQUENCE");
    EXPECT_EQ(rpc::ReasonOf(
                  replica.updates
                      .Act(*session,
                           Update("s-1", "r1", seq, "x=99,y=1,battery=4", move.action),
                           NeverStop)
                      .status()),
              "BAD_STATE");
    absl::StatusOr<v1::ActionResponse> applied =
        replica.updates.Act(*session, u, NeverStop);
    ASSERT_TRUE(applied.ok()) << applied.status();
    EXPECT_FALSE(applied->replayed());
    d = oracle.Observe(move.next, move.action).value();
    EXPECT_TRUE(SameDecision(applied->decision(), DecisionToProto(*plan, d)))
        << applied->decision().ShortDebugString();
    // A retry gets the same answer, marked; the same number with other content and an
    // old number are refused.
    absl::StatusOr<v1::ActionResponse> replay =
        replica.updates.Act(*session, u, NeverStop);
    ASSERT_TRUE(replay.ok()) << replay.status();
    EXPECT_TRUE(replay->replayed());
    EXPECT_TRUE(SameDecision(replay->decision(), applied->decision()));
    v1::GetActionRequest reused = u;
    reused.set_resync(true);
    EXPECT_EQ(rpc::ReasonOf(replica.updates.Act(*session, reused, NeverStop).status()),
              "SEQUENCE_REUSED");
    EXPECT_EQ(
        rpc::ReasonOf(replica.updates
                          .Act(*session,
                               Update("s-1", "r1", seq - 1, move.state, move.action),
                               NeverStop)
                          .status()),
        "STALE_SEQUENCE");
    absl::StatusOr<v1::Robot> view = replica.updates.View(*session, "r1");
    ASSERT_TRUE(view.ok());
    EXPECT_EQ(view->seq(), seq);
    EXPECT_EQ(store.LoadRobot("s-1", "r1")->seq, seq);
  }
}

TEST(RobotUpdatesTest, AFailedStoreWriteLeavesTheRobotAsItWas) {
  TestStore store(/*shared=*/false);
  const std::shared_ptr<const planning::Plan> plan = SolvedPlan(store);
  Replica replica(store, plan);
  std::shared_ptr<SessionState> session = NewSession(store, "s-1", "t");
  replica.registry.Add(session);
  ASSERT_TRUE(
      replica.updates.Create(*session, StartAt(kStart), "r1", 10, NeverStop).ok());
  planning::Executor oracle(plan, planning::Mode::kAlmostSureOnly);
  planning::Decision d =
      oracle.Start(mdp::ParseState(plan->model(), kStart).value()).value();
  std::mt19937_64 rng{11};
  for (uint64_t seq = 1; seq <= 10; ++seq) {
    const Move move = DrawMove(*plan, d, rng);
    const v1::GetActionRequest u = Update("s-1", "r1", seq, move.state, move.action);
    store.fail_updates = true;
    EXPECT_EQ(replica.updates.Act(*session, u, NeverStop).status().code(),
              absl::StatusCode::kUnavailable);
    EXPECT_EQ(replica.updates.View(*session, "r1")->seq(), seq - 1);
    store.fail_updates = false;
    // Applied once, on the state before the failed attempt: had the failed attempt
    // stepped the robot's executor, this decision would differ from the oracle's.
    absl::StatusOr<v1::ActionResponse> applied =
        replica.updates.Act(*session, u, NeverStop);
    ASSERT_TRUE(applied.ok()) << applied.status();
    EXPECT_FALSE(applied->replayed());
    d = oracle.Observe(move.next, move.action).value();
    ASSERT_TRUE(SameDecision(applied->decision(), DecisionToProto(*plan, d)))
        << "seq " << seq;
  }
}

TEST(RobotUpdatesTest, ReplicasOnASharedStoreMoveReplayAndDeleteTheSameRobot) {
  TestStore store(/*shared=*/true);
  const std::shared_ptr<const planning::Plan> plan = SolvedPlan(store);
  Replica a(store, plan);
  Replica b(store, plan);
  std::shared_ptr<SessionState> session_a = NewSession(store, "s-1", "t");
  a.registry.Add(session_a);
  ASSERT_TRUE(a.updates.Create(*session_a, StartAt(kStart), "r1", 10, NeverStop).ok());
  // B adopts the session and the robot from the store.
  absl::StatusOr<std::shared_ptr<SessionState>> found = b.registry.Find("t", "s-1");
  ASSERT_TRUE(found.ok()) << found.status();
  SessionState& session_b = **found;
  EXPECT_EQ(b.registry.num_robots(), 1u);

  planning::Executor oracle(plan, planning::Mode::kAlmostSureOnly);
  planning::Decision d =
      oracle.Start(mdp::ParseState(plan->model(), kStart).value()).value();
  std::mt19937_64 rng{3};
  for (uint64_t seq = 1; seq <= 20; ++seq) {
    SCOPED_TRACE(absl::StrCat("seq ", seq));
    // Odd updates go through A, even ones through B. The client then retries through
    // the other replica, which holds the robot a step behind: it loses its
    // compare-and-set, reads the robot again and replays the stored answer instead of
    // stepping twice.
    Replica& first = seq % 2 == 1 ? a : b;
    Replica& other = seq % 2 == 1 ? b : a;
    SessionState& s_first = seq % 2 == 1 ? *session_a : session_b;
    SessionState& s_other = seq % 2 == 1 ? session_b : *session_a;
    const Move move = DrawMove(*plan, d, rng);
    const v1::GetActionRequest u = Update("s-1", "r1", seq, move.state, move.action);
    absl::StatusOr<v1::ActionResponse> applied = first.updates.Act(s_first, u, NeverStop);
    ASSERT_TRUE(applied.ok()) << applied.status();
    EXPECT_FALSE(applied->replayed());
    d = oracle.Observe(move.next, move.action).value();
    EXPECT_TRUE(SameDecision(applied->decision(), DecisionToProto(*plan, d)));
    absl::StatusOr<v1::ActionResponse> retry = other.updates.Act(s_other, u, NeverStop);
    ASSERT_TRUE(retry.ok()) << retry.status();
    EXPECT_TRUE(retry->replayed());
    EXPECT_TRUE(SameDecision(retry->decision(), applied->decision()));
  }
  // Deleted through A: B finds it gone at its next update and forgets it.
  ASSERT_TRUE(store.DeleteRobot("s-1", "r1").ok());
  a.registry.DropRobot(*session_a, "r1");
  const Move move = DrawMove(*plan, d, rng);
  EXPECT_EQ(
      rpc::ReasonOf(
          b.updates
              .Act(session_b, Update("s-1", "r1", 21, move.state, move.action), NeverStop)
              .status()),
      "ROBOT_NOT_FOUND");
  EXPECT_EQ(a.registry.num_robots(), 0u);
  EXPECT_EQ(b.registry.num_robots(), 0u);
}

TEST(SessionRegistryTest, FindsAcrossReplicasHidesOtherTenantsAndForgetsDeletions) {
  TestStore store(/*shared=*/true);
  const std::shared_ptr<const planning::Plan> plan = SolvedPlan(store);
  Replica a(store, plan);
  Replica b(store, plan);
  std::shared_ptr<SessionState> mine = NewSession(store, "s-1", "t");
  a.registry.Add(mine);
  a.registry.Add(NewSession(store, "s-2", "other"));
  EXPECT_EQ(rpc::ReasonOf(b.registry.Find("t", "s-9").status()), "SESSION_NOT_FOUND");
  absl::StatusOr<std::vector<std::shared_ptr<SessionState>>> listed =
      b.registry.List("t");
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_EQ((*listed)[0]->id, "s-1");
  EXPECT_EQ(b.registry.num_sessions(), 0u);  // listed, not adopted
  EXPECT_EQ(rpc::ReasonOf(b.registry.Find("other", "s-1").status()), "SESSION_NOT_FOUND");
  ASSERT_TRUE(b.registry.Find("t", "s-1").ok());
  EXPECT_EQ(b.registry.num_sessions(), 1u);

  // Robots: the limit, and one id per session across replicas.
  ASSERT_TRUE(a.updates.Create(*mine, StartAt(kStart), "r1", 2, NeverStop).ok());
  SessionState& theirs = *b.registry.Find("t", "s-1").value();
  EXPECT_EQ(rpc::ReasonOf(
                b.updates.Create(theirs, StartAt(kStart), "r1", 2, NeverStop).status()),
            "ROBOT_EXISTS");
  ASSERT_TRUE(a.updates.Create(*mine, StartAt(kStart), "r2", 2, NeverStop).ok());
  EXPECT_EQ(rpc::ReasonOf(
                a.updates.Create(*mine, StartAt(kStart), "r3", 2, NeverStop).status()),
            "TOO_MANY_ROBOTS");
  EXPECT_TRUE(b.registry.FindRobot(theirs, "r2").ok());  // created through A

  // Deleted through A: B's next confirmed look-up forgets it.
  ASSERT_TRUE(store.DeleteSession("s-1").ok());
  a.registry.Forget(*mine);
  EXPECT_EQ(rpc::ReasonOf(b.registry.Find("t", "s-1").status()), "SESSION_NOT_FOUND");
  EXPECT_EQ(b.registry.num_sessions(), 0u);
  EXPECT_EQ(rpc::ReasonOf(
                a.updates.Create(*mine, StartAt(kStart), "r4", 9, NeverStop).status()),
            "SESSION_NOT_FOUND");
}

}  // namespace
}  // namespace opportune::server
