// Robots under store faults and across replicas, in process: a store that fails reads
// and writes on command, one that stores a write and then loses its reply, a hook
// between deciding a batch and committing it, and two replicas on one shared store
// that delete and re-create robots behind each other's back. The promise checked
// throughout: an answer is acknowledged only once the store has it, memory holds only
// what the store confirmed, and every replica answers what the store holds.
#include <atomic>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/notification.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "server/stored_answer.h"
#include "tests/server/forwarding_store.h"
#include "tests/server/robot_fixtures.h"

namespace opportune::server {
namespace {

using Code = absl::StatusCode;
using testing::NeverStop;

// A store that fails on command: `down` makes every call UNAVAILABLE (Redis killed
// or stalled past its timeout); `lose_replies` stores robot writes and then answers
// UNAVAILABLE (the reply lost on the way back); `before_commit` runs inside every robot
// write before it reaches the store (between deciding and committing).
class FaultyStore : public testing::ForwardingStore {
 public:
  FaultyStore(SessionStore* inner, bool shared)
      : ForwardingStore(inner), shared_(shared) {}
  explicit FaultyStore(bool shared) : shared_(shared) {}

  std::atomic<bool> down{false};
  std::atomic<int> lose_replies{0};
  std::function<void()> before_commit;
  std::function<void()> before_create;

  bool shared() const override { return shared_; }
  absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) override {
    if (before_commit) before_commit();
    if (down) return Down();
    absl::Status s = ForwardingStore::UpdateRobots(writes);
    if (s.ok() && lose_replies > 0) {
      --lose_replies;
      return Down();
    }
    return s;
  }
  absl::Status UpdateRobot(const StoredRobot& r, uint64_t expected) override {
    return UpdateRobots({RobotWrite{r, expected}});
  }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session,
                                        absl::string_view robot) override {
    if (down) return Down();
    return ForwardingStore::LoadRobot(session, robot);
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session) override {
    if (down) return Down();
    return ForwardingStore::LoadRobotsOf(session);
  }
  absl::StatusOr<StoredSession> LoadSession(absl::string_view id) override {
    if (down) return Down();
    return ForwardingStore::LoadSession(id);
  }
  absl::Status CreateRobot(const StoredRobot& r) override {
    if (before_create) before_create();
    if (down) return Down();
    absl::Status s = ForwardingStore::CreateRobot(r);
    if (s.ok() && lose_replies > 0) {
      --lose_replies;
      return Down();
    }
    return s;
  }

 private:
  static absl::Status Down() {
    return rpc::WithReason(absl::UnavailableError("session store: connection refused"),
                           "STORE_UNAVAILABLE");
  }
  bool shared_;
};

// One "server": a faulty store, the running example's plan, a replica holding session
// s-1 of tenant t.
struct OneReplica {
  explicit OneReplica(bool shared) : store(shared) { replica.registry.Add(session); }
  FaultyStore store;
  std::shared_ptr<const planning::Plan> plan = SolvedPlan(store);
  Replica replica{store, plan};
  std::shared_ptr<SessionState> session = NewSession(store, "s-1", "t");
};

// A robot of `replica` on the running example, with the executor that predicts what
// the service must answer (an update decided from any other state would differ).
struct TrackedRobot {
  std::string id;
  planning::Executor oracle;
  planning::Decision decision;
  uint64_t seq = 0;
};

TrackedRobot AddTracked(Replica& replica, SessionState& session,
                        const std::shared_ptr<const planning::Plan>& plan,
                        const std::string& id, const std::string& start = kStart) {
  EXPECT_TRUE(replica.updates.Create(session, StartAt(start), id, 100, NeverStop).ok());
  TrackedRobot r{id, planning::Executor(plan, planning::Mode::kAlmostSureOnly), {}};
  r.decision = r.oracle.Start(mdp::ParseState(plan->model(), start).value()).value();
  return r;
}

// The robot's next update as a client following the plan sends it; `Accept` steps the
// oracle once the service acknowledged it.
struct RobotStep {
  v1::GetActionRequest update;
  Move move;
};
RobotStep NextStep(const planning::Plan& plan, const std::string& session,
                   const TrackedRobot& r, std::mt19937_64& rng) {
  const Move move = DrawMove(plan, r.decision, rng);
  return {Update(session, r.id, r.seq + 1, move.state, move.action), move};
}
void Accept(const planning::Plan& plan, TrackedRobot& r, const RobotStep& step,
            const v1::ActionResponse& answer) {
  r.decision = r.oracle.Observe(step.move.next, step.move.action).value();
  ++r.seq;
  EXPECT_EQ(answer.seq(), r.seq);
  EXPECT_TRUE(SameDecision(answer.decision(), DecisionToProto(plan, r.decision)))
      << r.id << " seq " << r.seq << ": " << answer.decision().ShortDebugString();
}

// `r`'s next update through `replica`, alone or in a batch of one: it must apply as
// the oracle says.
void MoveOnce(Replica& replica, SessionState& session, const planning::Plan& plan,
              TrackedRobot& r, std::mt19937_64& rng, bool batched = false) {
  const RobotStep step = NextStep(plan, session.id, r, rng);
  std::vector<RobotUpdates::BatchItem> batch = {{&session, &step.update}};
  absl::StatusOr<v1::ActionResponse> a =
      batched ? replica.updates.ActBatch(batch, NeverStop)[0]
              : replica.updates.Act(session, step.update, NeverStop);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->replayed());
  Accept(plan, r, step, *a);
}

TEST(StoreFaultsTest, ABatchIsNeverReplayedFromWhatTheStoreDidNotConfirm) {
  // A shared store (as Redis): the batch fails while the store is down, and so does its
  // retry, until the store is back; then it is applied, once.
  OneReplica one(/*shared=*/true);
  auto& [store, plan, replica, session] = one;
  std::vector<TrackedRobot> robots;
  for (const char* id : {"r1", "r2", "r3"}) {
    robots.push_back(AddTracked(replica, *session, plan, id));
  }
  std::mt19937_64 rng{5};
  for (int round = 0; round < 20; ++round) {
    SCOPED_TRACE(absl::StrCat("round ", round));
    std::vector<RobotStep> steps;
    std::vector<v1::GetActionRequest> updates;
    for (const TrackedRobot& r : robots) {
      steps.push_back(NextStep(*plan, "s-1", r, rng));
      updates.push_back(steps.back().update);
    }
    std::vector<RobotUpdates::BatchItem> batch;
    for (const auto& u : updates) batch.push_back({session.get(), &u});
    store.down = true;
    for (int attempt = 0; attempt < 3; ++attempt) {  // the client retries meanwhile
      for (const auto& answer : replica.updates.ActBatch(batch, NeverStop)) {
        EXPECT_EQ(answer.status().code(), Code::kUnavailable) << answer.status();
      }
      for (const auto& u : updates) {
        EXPECT_EQ(replica.updates.Act(*session, u, NeverStop).status().code(),
                  Code::kUnavailable);
      }
    }
    store.down = false;
    std::vector<absl::StatusOr<v1::ActionResponse>> answers =
        replica.updates.ActBatch(batch, NeverStop);
    for (size_t i = 0; i < robots.size(); ++i) {
      ASSERT_TRUE(answers[i].ok()) << answers[i].status();
      EXPECT_FALSE(answers[i]->replayed());
      Accept(*plan, robots[i], steps[i], *answers[i]);
      EXPECT_EQ(store.LoadRobot("s-1", robots[i].id)->seq, robots[i].seq);
    }
  }
}

TEST(StoreFaultsTest, ABatchOnAStoreThatIsNotSharedChangesNoRobotWhenItsCommitFails) {
  OneReplica one(/*shared=*/false);
  auto& [store, plan, replica, session] = one;
  TrackedRobot r = AddTracked(replica, *session, plan, "r1");
  std::mt19937_64 rng{9};
  for (int round = 0; round < 30; ++round) {
    const RobotStep step = NextStep(*plan, "s-1", r, rng);
    std::vector<RobotUpdates::BatchItem> batch = {{session.get(), &step.update}};
    store.down = true;
    EXPECT_EQ(replica.updates.ActBatch(batch, NeverStop)[0].status().code(),
              Code::kUnavailable);
    EXPECT_EQ(replica.updates.View(*session, "r1")->seq(), r.seq);  // memory unchanged
    store.down = false;
    absl::StatusOr<v1::ActionResponse> answer =
        replica.updates.ActBatch(batch, NeverStop)[0];
    ASSERT_TRUE(answer.ok()) << answer.status();
    EXPECT_FALSE(answer->replayed());
    Accept(*plan, r, step, *answer);
  }
}

TEST(StoreFaultsTest, AWriteStoredWhoseReplyWasLostIsReplayedNotAppliedAgain) {
  OneReplica one(/*shared=*/true);
  auto& [store, plan, replica, session] = one;
  TrackedRobot r = AddTracked(replica, *session, plan, "r1");
  std::mt19937_64 rng{13};
  for (int round = 0; round < 20; ++round) {
    const RobotStep step = NextStep(*plan, "s-1", r, rng);
    store.lose_replies = 1;
    const bool batched = round % 2 == 0;
    std::vector<RobotUpdates::BatchItem> batch = {{session.get(), &step.update}};
    absl::StatusOr<v1::ActionResponse> lost =
        batched ? replica.updates.ActBatch(batch, NeverStop)[0]
                : replica.updates.Act(*session, step.update, NeverStop);
    EXPECT_EQ(lost.status().code(), Code::kUnavailable);
    // Stored nonetheless: the retry is its replay, not a second step.
    absl::StatusOr<v1::ActionResponse> retry =
        batched ? replica.updates.ActBatch(batch, NeverStop)[0]
                : replica.updates.Act(*session, step.update, NeverStop);
    ASSERT_TRUE(retry.ok()) << retry.status();
    EXPECT_TRUE(retry->replayed());
    Accept(*plan, r, step, *retry);
    EXPECT_EQ(store.LoadRobot("s-1", "r1")->seq, r.seq);
  }
}

TEST(StoreFaultsTest, OverlappingBatchesOnOneRobotWaitForTheCommitBeforeThem) {
  // A client reconnects and resends while the old handler is still inside its batch's
  // commit: the second batch must decide on what the first stored, not on what the
  // first had decided and not yet stored.
  OneReplica one(/*shared=*/false);
  auto& [store, plan, replica, session] = one;
  TrackedRobot r = AddTracked(replica, *session, plan, "r1");
  std::mt19937_64 rng{17};
  const RobotStep first = NextStep(*plan, "s-1", r, rng);
  planning::Executor after_first = r.oracle;
  const planning::Decision d1 =
      after_first.Observe(first.move.next, first.move.action).value();
  TrackedRobot ahead = r;  // the robot as it is once `first` is stored
  ahead.oracle = after_first;
  ahead.decision = d1;
  ahead.seq = 1;
  const RobotStep second = NextStep(*plan, "s-1", ahead, rng);

  absl::Notification in_commit, release;
  std::atomic<int> commits{0};
  store.before_commit = [&] {
    if (commits++ == 0) {
      in_commit.Notify();
      release.WaitForNotificationWithTimeout(absl::Seconds(10));
    }
  };
  absl::StatusOr<v1::ActionResponse> old_answer = absl::UnknownError("not run");
  std::thread old_handler([&] {
    std::vector<RobotUpdates::BatchItem> batch = {{session.get(), &first.update}};
    old_answer = replica.updates.ActBatch(batch, NeverStop)[0];
  });
  ASSERT_TRUE(in_commit.WaitForNotificationWithTimeout(absl::Seconds(10)));
  std::vector<absl::StatusOr<v1::ActionResponse>> resent;
  std::thread new_handler([&] {
    std::vector<RobotUpdates::BatchItem> batch = {{session.get(), &first.update},
                                                  {session.get(), &second.update}};
    resent = replica.updates.ActBatch(batch, NeverStop);
  });
  absl::SleepFor(absl::Milliseconds(100));  // the resend reaches the robot meanwhile
  release.Notify();
  old_handler.join();
  new_handler.join();
  ASSERT_TRUE(old_answer.ok()) << old_answer.status();
  EXPECT_FALSE(old_answer->replayed());
  Accept(*plan, r, first, *old_answer);
  ASSERT_EQ(resent.size(), 2u);
  ASSERT_TRUE(resent[0].ok()) << resent[0].status();
  EXPECT_TRUE(resent[0]->replayed());
  ASSERT_TRUE(resent[1].ok()) << resent[1].status();
  EXPECT_FALSE(resent[1]->replayed());
  Accept(*plan, r, second, *resent[1]);
  // Memory and store agree, and the robot takes its next update.
  EXPECT_EQ(replica.updates.View(*session, "r1")->seq(), 2u);
  EXPECT_EQ(store.LoadRobot("s-1", "r1")->seq, 2u);
  const RobotStep third = NextStep(*plan, "s-1", r, rng);
  absl::StatusOr<v1::ActionResponse> next =
      replica.updates.Act(*session, third.update, NeverStop);
  ASSERT_TRUE(next.ok()) << next.status();
  Accept(*plan, r, third, *next);
}

TEST(StoreFaultsTest, AnUpdateWaitingBehindAnotherOnesStoreWriteStopsAtItsDeadline) {
  // The store stalls inside one update's write (Redis under SIGSTOP, a slow disk): an
  // update of the same robot meanwhile waits with its own deadline, not the store's.
  OneReplica one(/*shared=*/false);
  auto& [store, plan, replica, session] = one;
  TrackedRobot r = AddTracked(replica, *session, plan, "r1");
  std::mt19937_64 rng{29};
  const RobotStep step = NextStep(*plan, "s-1", r, rng);
  absl::Notification in_write, release;
  store.before_commit = [&] {
    in_write.Notify();
    release.WaitForNotificationWithTimeout(absl::Seconds(20));
  };
  absl::StatusOr<v1::ActionResponse> stalled = absl::UnknownError("not run");
  std::thread writer(
      [&] { stalled = replica.updates.Act(*session, step.update, NeverStop); });
  ASSERT_TRUE(in_write.WaitForNotificationWithTimeout(absl::Seconds(10)));
  // The caller's deadline passes after a few polls.
  std::atomic<int> polls{0};
  const StopFn deadline = [&polls]() -> absl::Status {
    return ++polls > 5 ? absl::DeadlineExceededError("the call's deadline passed")
                       : absl::OkStatus();
  };
  absl::Notification waited;
  absl::StatusOr<v1::ActionResponse> single = absl::UnknownError("not run");
  absl::StatusOr<v1::Robot> view = absl::UnknownError("not run");
  std::vector<absl::StatusOr<v1::ActionResponse>> batch;
  std::thread waiter([&] {
    single = replica.updates.Act(*session, step.update, deadline);
    polls = 0;
    view = replica.updates.View(*session, "r1", deadline);
    polls = 0;
    std::vector<RobotUpdates::BatchItem> items = {{session.get(), &step.update}};
    batch = replica.updates.ActBatch(items, deadline);
    waited.Notify();
  });
  const bool stopped_meanwhile = waited.WaitForNotificationWithTimeout(absl::Seconds(10));
  release.Notify();
  writer.join();
  waiter.join();
  EXPECT_TRUE(stopped_meanwhile) << "the waiter waited for the stalled write";
  EXPECT_EQ(single.status().code(), Code::kDeadlineExceeded) << single.status();
  EXPECT_EQ(view.status().code(), Code::kDeadlineExceeded) << view.status();
  ASSERT_EQ(batch.size(), 1u);
  EXPECT_EQ(batch[0].status().code(), Code::kDeadlineExceeded) << batch[0].status();
  ASSERT_TRUE(stalled.ok()) << stalled.status();
  Accept(*plan, r, step, *stalled);
}

TEST(StoreFaultsTest, ACreationWaitingOnTheStoreHoldsNoLockOfItsSession) {
  OneReplica one(/*shared=*/false);
  auto& [store, plan, replica, session] = one;
  AddTracked(replica, *session, plan, "r1");
  absl::Notification in_create, release;
  store.before_create = [&] {
    in_create.Notify();
    release.WaitForNotificationWithTimeout(absl::Seconds(20));
  };
  absl::StatusOr<v1::Robot> slow = absl::UnknownError("not run");
  std::thread creator([&] {
    slow = replica.updates.Create(*session, StartAt(kStart), "r2", 2, NeverStop);
  });
  ASSERT_TRUE(in_create.WaitForNotificationWithTimeout(absl::Seconds(10)));
  store.before_create = nullptr;
  // Meanwhile the session answers: its robots, its summary; the creation in flight
  // holds its id and its place under the limit.
  absl::Notification answered;
  std::thread other([&] {
    EXPECT_TRUE(replica.updates.View(*session, "r1").ok());
    EXPECT_EQ(Describe(*session).robots(), 1);
    EXPECT_EQ(rpc::ReasonOf(
                  replica.updates.Create(*session, StartAt(kStart), "r2", 9, NeverStop)
                      .status()),
              "ROBOT_EXISTS");
    EXPECT_EQ(rpc::ReasonOf(
                  replica.updates.Create(*session, StartAt(kStart), "r3", 2, NeverStop)
                      .status()),
              "TOO_MANY_ROBOTS");
    answered.Notify();
  });
  const bool meanwhile = answered.WaitForNotificationWithTimeout(absl::Seconds(10));
  release.Notify();
  creator.join();
  other.join();
  EXPECT_TRUE(meanwhile) << "the session waited for the store's write of a creation";
  ASSERT_TRUE(slow.ok()) << slow.status();
  EXPECT_EQ(replica.registry.num_robots(), 2u);
}

// Two replicas on one shared store.
struct Replicas {
  std::unique_ptr<SessionStore> shared = NewMemorySessionStore();
  FaultyStore a_store{shared.get(), /*shared=*/true};
  FaultyStore b_store{shared.get(), /*shared=*/true};
  std::shared_ptr<const planning::Plan> plan = SolvedPlan(*shared);
  Replica a{a_store, plan};
  Replica b{b_store, plan};
  std::shared_ptr<SessionState> session_a = NewSession(*shared, "s-1", "t");
  std::shared_ptr<SessionState> session_b;  // held as a call holds it
  Replicas() {
    a.registry.Add(session_a);
    session_b = b.registry.Find("t", "s-1").value();
  }
};

TEST(StoreFaultsTest, ARobotDeletedAndCreatedAgainElsewhereIsTheNewOneEverywhere) {
  Replicas p;
  std::mt19937_64 rng{21};
  // Starts that differ in place and battery: an update meant for one is impossible or
  // decided differently from the other.
  const std::vector<std::string> starts = {kStart, "x=0,y=0,battery=4",
                                           "x=2,y=3,battery=3", "x=1,y=1,battery=2"};
  TrackedRobot r = AddTracked(p.a, *p.session_a, p.plan, "r1", starts[0]);
  for (int round = 1; round <= 12; ++round) {
    SCOPED_TRACE(absl::StrCat("round ", round));
    // A moves the robot a few steps, so A holds it at some seq...
    for (int k = 0; k < round % 3; ++k) MoveOnce(p.a, *p.session_a, *p.plan, r, rng);
    // ...then B deletes it and creates it again elsewhere, and moves the new one to the
    // same seq as often as not.
    ASSERT_TRUE(p.b_store.DeleteRobot("s-1", "r1").ok());
    p.b.registry.DropRobot(*p.session_b, "r1");
    const uint64_t old_seq = r.seq;
    r = AddTracked(p.b, *p.session_b, p.plan, "r1",
                   starts[size_t(round) % starts.size()]);
    for (uint64_t k = 0; k < (round % 2 == 0 ? old_seq : 0); ++k) {
      MoveOnce(p.b, *p.session_b, *p.plan, r, rng);
    }
    // A's next update of the new robot is decided on the new robot: alone and batched.
    MoveOnce(p.a, *p.session_a, *p.plan, r, rng, /*batched=*/round % 2 == 1);
    EXPECT_EQ(p.a.updates.View(*p.session_a, "r1")->seq(), r.seq);
    EXPECT_EQ(p.b.updates.View(*p.session_b, "r1")->seq(), r.seq);
  }
}

TEST(StoreFaultsTest, AReplicaBehindTheStoreCatchesUpInsteadOfRefusing) {
  Replicas p;
  std::mt19937_64 rng{25};
  TrackedRobot r = AddTracked(p.a, *p.session_a, p.plan, "r1");
  ASSERT_TRUE(p.b.updates.View(*p.session_b, "r1").ok());  // B holds it too
  for (int round = 0; round < 10; ++round) {
    SCOPED_TRACE(absl::StrCat("round ", round));
    // B moves it on by a few updates A does not see...
    for (int k = 0; k <= round % 3; ++k) MoveOnce(p.b, *p.session_b, *p.plan, r, rng);
    // ...and the next one reaches A, whose memory is behind: applied, not refused as
    // skipping ahead; and that update retried through B is a replay.
    const RobotStep step = NextStep(*p.plan, "s-1", r, rng);
    std::vector<RobotUpdates::BatchItem> batch = {{p.session_a.get(), &step.update}};
    absl::StatusOr<v1::ActionResponse> a =
        round % 2 == 0 ? p.a.updates.Act(*p.session_a, step.update, NeverStop)
                       : p.a.updates.ActBatch(batch, NeverStop)[0];
    ASSERT_TRUE(a.ok()) << a.status();
    EXPECT_FALSE(a->replayed());
    Accept(*p.plan, r, step, *a);
    absl::StatusOr<v1::ActionResponse> again =
        p.b.updates.Act(*p.session_b, step.update, NeverStop);
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_TRUE(again->replayed());
    EXPECT_TRUE(SameDecision(again->decision(), a->decision()));
  }
}

TEST(StoreFaultsTest, SeqZeroRepeatsOnlyTheCreation) {
  OneReplica one(/*shared=*/false);
  auto& [store, plan, replica, session] = one;
  AddTracked(replica, *session, plan, "r1");
  absl::StatusOr<v1::ActionResponse> same =
      replica.updates.Act(*session, Update("s-1", "r1", 0, kStart, ""), NeverStop);
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_TRUE(same->replayed());
  for (const auto& [state, action] : std::vector<std::pair<std::string, std::string>>{
           {"x=1,y=1,battery=3", ""}, {"x=1,y=1,battery=3", "west"}, {kStart, "west"}}) {
    EXPECT_EQ(
        rpc::ReasonOf(replica.updates
                          .Act(*session, Update("s-1", "r1", 0, state, action), NeverStop)
                          .status()),
        "SEQUENCE_REUSED")
        << state << " " << action;
  }
  // A robot stored before creations had fingerprints: the same rule, by the state.
  StoredRobot legacy = store.LoadRobot("s-1", "r1").value();
  legacy.robot_id = "old";
  StoredAnswer answer = DecodeStoredAnswer(legacy.last_response).value();
  answer.response.set_robot_id("old");
  legacy.last_response = EncodeStoredAnswer(answer.response, "");
  ASSERT_TRUE(store.CreateRobot(legacy).ok());
  Replica restarted(store, plan);
  auto reloaded = SessionRegistry::SessionFromStore(store.LoadSession("s-1").value(),
                                                    store.LoadRobotsOf("s-1").value())
                      .value();
  restarted.registry.Add(reloaded);
  EXPECT_TRUE(
      restarted.updates.Act(*reloaded, Update("s-1", "old", 0, "2,1,4", ""), NeverStop)
          ->replayed());
  EXPECT_EQ(
      rpc::ReasonOf(
          restarted.updates
              .Act(*reloaded, Update("s-1", "old", 0, "x=1,y=1,battery=3", ""), NeverStop)
              .status()),
      "SEQUENCE_REUSED");
}

TEST(StoreFaultsTest, RobotCountsStayExactWhenAnotherReplicaDeletesTheSession) {
  Replicas p;
  for (const char* id : {"r1", "r2", "r3"}) AddTracked(p.a, *p.session_a, p.plan, id);
  for (const char* id : {"r1", "r2", "r3"})
    ASSERT_TRUE(p.b.updates.View(*p.session_b, id).ok());
  EXPECT_EQ(p.b.registry.num_robots(), 3u);
  ASSERT_TRUE(p.a_store.DeleteSession("s-1").ok());
  p.a.registry.Forget(*p.session_a);
  EXPECT_EQ(p.a.registry.num_robots(), 0u);
  // B finds a robot gone, then the session gone, then asks about a robot again.
  EXPECT_EQ(p.b.updates.View(*p.session_b, "r1").status().code(), Code::kNotFound);
  EXPECT_EQ(p.b.registry.num_robots(), 2u);
  EXPECT_EQ(rpc::ReasonOf(p.b.registry.Find("t", "s-1").status()), "SESSION_NOT_FOUND");
  EXPECT_EQ(p.b.registry.num_robots(), 0u);
  EXPECT_FALSE(p.b.updates.View(*p.session_b, "r2").ok());
  p.b.registry.DropRobot(*p.session_b, "r3");
  EXPECT_EQ(p.b.registry.num_robots(), 0u);
}

// The service's manager on a store of the test's.
struct ManagerOn {
  explicit ManagerOn(std::unique_ptr<SessionStore> store, ServerLimits limits = {})
      : manager(SessionManager::Create(std::move(store), limits, &metrics).value()) {}
  Metrics metrics;
  std::unique_ptr<SessionManager> manager;
  std::string NewSessionId() {
    return manager
        ->CreateSession("t", testing::RunningExampleRequest(), nullptr, NeverStop)
        .value()
        .id();
  }
};

TEST(StoreFaultsTest, ACreationRetriedWithItsRequestIdFindsItsRobot) {
  auto owned = std::make_unique<FaultyStore>(/*shared=*/false);
  FaultyStore* store = owned.get();
  ManagerOn m(std::move(owned));
  const std::string session = m.NewSessionId();
  v1::CreateRobotRequest create;
  create.set_session_id(session);
  create.set_robot_id("r1");
  create.set_state(kStart);
  create.set_request_id("7c9e6679-7425-40de-944b-e07fc1f90ae7");
  // The first reply is lost after the robot was stored.
  store->lose_replies = 1;
  EXPECT_EQ(m.manager->CreateRobot("t", create, NeverStop).status().code(),
            Code::kUnavailable);
  absl::StatusOr<v1::Robot> retried = m.manager->CreateRobot("t", create, NeverStop);
  ASSERT_TRUE(retried.ok()) << retried.status();
  EXPECT_EQ(retried->seq(), 0u);
  absl::StatusOr<v1::Robot> again = m.manager->CreateRobot("t", create, NeverStop);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->SerializeAsString(), retried->SerializeAsString());
  // Without the request id, or with another state, it is another creation.
  v1::CreateRobotRequest other = create;
  other.set_state("x=1,y=1,battery=3");
  EXPECT_EQ(rpc::ReasonOf(m.manager->CreateRobot("t", other, NeverStop).status()),
            "ROBOT_EXISTS");
  other = create;
  other.clear_request_id();
  EXPECT_EQ(rpc::ReasonOf(m.manager->CreateRobot("t", other, NeverStop).status()),
            "ROBOT_EXISTS");
  // Once the robot has moved, the creation is history.
  v1::GetActionRequest move = Update(session, "r1", 1, "x=1,y=1,battery=3", "west");
  ASSERT_TRUE(m.manager->Act("t", move, NeverStop).ok());
  EXPECT_EQ(rpc::ReasonOf(m.manager->CreateRobot("t", create, NeverStop).status()),
            "ROBOT_EXISTS");
  // A server-named robot is named after its request id, so a retry finds it.
  v1::CreateRobotRequest unnamed = create;
  unnamed.clear_robot_id();
  unnamed.set_request_id("retry-me");
  absl::StatusOr<v1::Robot> first = m.manager->CreateRobot("t", unnamed, NeverStop);
  absl::StatusOr<v1::Robot> second = m.manager->CreateRobot("t", unnamed, NeverStop);
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->robot_id(), second->robot_id());
  v1::ListRobotsRequest list;
  list.set_session_id(session);
  EXPECT_EQ(m.manager->ListRobots("t", list)->robots_size(), 2);
  unnamed.set_request_id("bad id!");
  EXPECT_EQ(rpc::ReasonOf(m.manager->CreateRobot("t", unnamed, NeverStop).status()),
            "BAD_REQUEST_ID");
}

TEST(StoreFaultsTest, ConcurrentCreationsDoNotPassTheSessionLimit) {
  ServerLimits limits;
  limits.max_sessions = 2;
  ManagerOn m(NewMemorySessionStore(), limits);
  // Identical requests share one solve, so that all of them reach the limit's check
  // at once.
  std::atomic<int> created{0}, refused{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 6; ++i) {
    threads.emplace_back([&] {
      absl::StatusOr<v1::Session> s = m.manager->CreateSession(
          "t", testing::RunningExampleRequest(), nullptr, NeverStop);
      if (s.ok()) ++created;
      if (rpc::ReasonOf(s.status()) == "TOO_MANY_SESSIONS") ++refused;
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(created.load(), 2);
  EXPECT_EQ(refused.load(), 4);
  EXPECT_EQ(m.manager->num_sessions(), 2u);
  // A failed creation gives its place back.
  ASSERT_TRUE(
      m.manager->DeleteSession("t", m.manager->ListSessions("t", {})->sessions(0).id())
          .ok());
  v1::CreateSessionRequest bad = testing::RunningExampleRequest();
  bad.mutable_specification()->set_text("garbage ((");
  EXPECT_FALSE(m.manager->CreateSession("t", bad, nullptr, NeverStop).ok());
  EXPECT_TRUE(
      m.manager->CreateSession("t", testing::RunningExampleRequest(), nullptr, NeverStop)
          .ok());
}

TEST(StoreFaultsTest, ARebuildAfterARestartHoldsNoRobotLockWhileItSolves) {
  // The plan is rebuilt from the stored model on first use: the first update after a
  // restart solves, and another update of the same robot meanwhile must not wait for
  // that solve behind the robot's lock (it solves itself, or waits with its own stop).
  auto shared = std::shared_ptr<SessionStore>(NewMemorySessionStore());
  std::string session;
  {
    ManagerOn before(std::make_unique<FaultyStore>(shared.get(), false));
    session = before.NewSessionId();
    v1::CreateRobotRequest create;
    create.set_session_id(session);
    create.set_robot_id("r1");
    create.set_state(kStart);
    ASSERT_TRUE(before.manager->CreateRobot("t", create, NeverStop).ok());
  }
  // After the restart the first model read blocks until released.
  class BlockingStore : public FaultyStore {
   public:
    using FaultyStore::FaultyStore;
    absl::Notification reading, release;
    std::atomic<int> reads{0};
    absl::StatusOr<std::string> GetBlob(absl::string_view sha) override {
      if (reads++ == 0) {
        reading.Notify();
        release.WaitForNotificationWithTimeout(absl::Seconds(20));
      }
      return FaultyStore::GetBlob(sha);
    }
  };
  auto owned = std::make_unique<BlockingStore>(shared.get(), false);
  BlockingStore* store = owned.get();
  ManagerOn after(std::move(owned));
  const v1::GetActionRequest update =
      Update(session, "r1", 1, "x=1,y=1,battery=3", "west");
  absl::StatusOr<v1::ActionResponse> first = absl::UnknownError("not run");
  std::thread rebuilding([&] { first = after.manager->Act("t", update, NeverStop); });
  ASSERT_TRUE(store->reading.WaitForNotificationWithTimeout(absl::Seconds(10)));
  absl::Notification second_done;
  absl::StatusOr<v1::ActionResponse> second = absl::UnknownError("not run");
  std::thread other([&] {
    second = after.manager->Act("t", update, NeverStop);
    second_done.Notify();
  });
  const bool answered_meanwhile =
      second_done.WaitForNotificationWithTimeout(absl::Seconds(10));
  store->release.Notify();
  rebuilding.join();
  other.join();
  EXPECT_TRUE(answered_meanwhile) << "the second update waited for the first's rebuild";
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_NE(first->replayed(), second->replayed());  // one applied it, one replayed it
}

}  // namespace
}  // namespace opportune::server
