// The shared Redis store: the store contract against a real redis-server, and two
// server replicas sharing it — a session created on one is adopted by the other, a
// robot's updates alternate between replicas, racing writers on two replicas never
// both apply an update, and a replica killed mid-run is replaced by the other.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "server/session_store.h"
#include "tests/server/server_process.h"
#include "tests/server/store_contract.h"

namespace opportune::testing {
namespace {

// redis-server on a free loopback port, nothing persisted, stopped with the object.
class RedisProcess {
 public:
  explicit RedisProcess(int port = FreePort())
      : port_(port),
        process_({"redis-server", "--port", absl::StrCat(port_), "--bind", "127.0.0.1",
                  "--save", "", "--appendonly", "no"}) {
    WaitForPort(port_);
  }
  bool ready() const { return server::OpenRedisSessionStore(url()).ok(); }
  std::string url() const { return absl::StrCat("redis://127.0.0.1:", port_); }
  int port() const { return port_; }

 private:
  int port_;
  ChildProcess process_;
};

server::StoredRobot Robot(const std::string& session, const std::string& id,
                          uint64_t seq) {
  server::StoredRobot r;
  r.session_id = session;
  r.robot_id = id;
  r.seq = seq;
  r.aim = -1;
  r.last_response = absl::StrCat("answer ", seq, std::string("\0\xff", 2));
  return r;
}

TEST(RedisStoreTest, ReconnectsWhenRedisComesBack) {
  const int port = FreePort();
  auto redis = std::make_unique<RedisProcess>(port);
  ASSERT_TRUE(redis->ready());
  auto store = server::OpenSessionStore(redis->url()).value();
  ASSERT_TRUE(store->PutSession({"s1", "alpha", 1, "a"}).ok());
  // Several connections in the pool, as concurrent handlers leave it.
  std::vector<std::thread> readers;
  for (int i = 0; i < 4; ++i) {
    readers.emplace_back([&] { EXPECT_TRUE(store->LoadSession("s1").ok()); });
  }
  for (std::thread& t : readers) t.join();
  redis.reset();  // stopped; it kept nothing (no persistence configured)
  EXPECT_EQ(store->LoadSession("s1").status().code(), absl::StatusCode::kUnavailable);
  redis = std::make_unique<RedisProcess>(port);
  ASSERT_TRUE(redis->ready());
  // The broken connections are replaced on the first call.
  EXPECT_EQ(store->LoadSession("s1").status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(store->PutSession({"s1", "alpha", 1, "a"}).ok());
  EXPECT_TRUE(store->LoadSession("s1").ok());
}

TEST(RedisStoreTest, KeepsTheRobotWriteContract) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  auto store = server::OpenSessionStore(redis.url()).value();
  CheckRobotWriteContract(*store);
}

TEST(RedisStoreTest, ErrorRepliesKeepTheirWordsAndMapToCodes) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  auto store = server::OpenSessionStore(redis.url()).value();
  ASSERT_TRUE(store->PutSession({"s1", "alpha", 1, "a"}).ok());
  // Redis out of memory (maxmemory below what it uses, nothing to evict): every write
  // is refused with OOM, which is the client's RESOURCE_EXHAUSTED, not INTERNAL.
  ASSERT_EQ(std::system(absl::StrCat("redis-cli -p ", redis.port(),
                                     " config set maxmemory 1 >/dev/null")
                            .c_str()),
            0);
  const absl::Status s = store->PutSession({"s2", "alpha", 2, "b"});
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_EQ(rpc::ReasonOf(s), "STORE_FULL");
  EXPECT_NE(s.message().find("OOM"), absl::string_view::npos) << s;
  EXPECT_TRUE(store->LoadSession("s1").ok());  // reads go on
}

TEST(RedisStoreTest, KeepsTheStoreContract) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  auto store = server::OpenSessionStore(redis.url()).value();
  EXPECT_TRUE(store->shared());
  const std::string data("blob\0bytes", 10);
  ASSERT_TRUE(store->PutBlob("ab", data).ok());
  ASSERT_TRUE(store->PutBlob("ab", data).ok());
  EXPECT_EQ(store->GetBlob("ab").value(), data);
  EXPECT_EQ(store->CountBlobs().value(), 1u);
  EXPECT_EQ(store->GetBlob("cd").status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(store->PutSession({"s1", "alpha", 7, std::string("req\0", 4)}).ok());
  ASSERT_TRUE(store->PutSession({"s2", "beta", 8, "r2"}).ok());
  EXPECT_EQ(store->LoadSession("s1")->request, std::string("req\0", 4));
  EXPECT_EQ(store->LoadSession("nope").status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(store->CreateRobot(Robot("s1", "r", 0)).ok());
  server::StoredRobot other = Robot("s1", "r", 0);
  other.incarnation = 5;  // another creation of the same id
  EXPECT_EQ(store->CreateRobot(other).code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store->CreateRobot(Robot("gone", "r", 0)).code(),
            absl::StatusCode::kNotFound);
  ASSERT_TRUE(store->UpdateRobot(Robot("s1", "r", 1), 0).ok());
  EXPECT_EQ(store->UpdateRobot(Robot("s1", "r", 1), 0).code(),
            absl::StatusCode::kAborted);
  EXPECT_EQ(store->LoadRobot("s1", "r")->last_response,
            Robot("s1", "r", 1).last_response);
  EXPECT_EQ(store->LoadRobot("s1", "r")->aim, -1);
  ASSERT_TRUE(store->CreateRobot(Robot("s2", "q", 0)).ok());
  EXPECT_EQ(store->LoadRobots()->size(), 2u);
  ASSERT_TRUE(store->DeleteSession("s1").ok());
  EXPECT_EQ(store->LoadSessions()->size(), 1u);
  EXPECT_EQ(store->LoadRobotsOf("s1")->size(), 0u);
  EXPECT_EQ(store->UpdateRobot(Robot("s1", "r", 2), 1).code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(server::OpenSessionStore("redis://127.0.0.1:1").status().code(),
            absl::StatusCode::kUnavailable);
}

TEST(RedisStoreTest, TwoReplicasShareSessionsAndRobots) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  const std::string dir = MakeTempDir("replicas");
  auto a = ServerProcess::Start(dir + "", {"--store=" + redis.url()});
  ASSERT_TRUE(a.ok()) << a.status();
  const std::string dir_b = MakeTempDir("replica-b");
  auto b = ServerProcess::Start(dir_b, {"--store=" + redis.url()});
  ASSERT_TRUE(b.ok()) << b.status();
  auto on_a = (*a)->Connect().value();
  auto on_b = (*b)->Connect().value();

  absl::StatusOr<v1::Session> session =
      on_a->CreateSession(RunningExampleRequest("po2.pref"));
  ASSERT_TRUE(session.ok()) << session.status();
  // B never saw the creation: it adopts the session from Redis.
  absl::StatusOr<v1::Session> seen = on_b->GetSession(session->id());
  ASSERT_TRUE(seen.ok()) << seen.status();
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("shared");
  create.set_state("x=2,y=1,battery=4");
  ASSERT_TRUE(on_b->CreateRobot(create).ok());
  EXPECT_EQ(rpc::ReasonOf(on_a->CreateRobot(create).status()), "ROBOT_EXISTS");

  // Updates alternate between the replicas; every answer equals the local executor's.
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  planning::Executor local(plan, planning::Mode::kAlmostSureOnly);
  planning::Decision d =
      local.Start(mdp::ParseState(m, "x=2,y=1,battery=4").value()).value();
  std::mt19937_64 rng(5);
  for (uint64_t seq = 1; seq <= 12; ++seq) {
    const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
    const mdp::StateIndex next = m.successor(
        m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c)));
    d = local.Observe(next, m.action(c)).value();
    v1::GetActionRequest u;
    u.set_session_id(session->id());
    u.set_robot_id("shared");
    u.set_seq(seq);
    u.set_state(m.StateName(next));
    u.set_action(m.action(c));
    client::Client& replica = seq % 2 == 0 ? *on_a : *on_b;
    absl::StatusOr<v1::ActionResponse> r = replica.GetAction(u);
    ASSERT_TRUE(r.ok()) << "seq " << seq << ": " << r.status();
    const v1::Decision want = server::DecisionToProto(*plan, d);
    EXPECT_EQ(r->decision().state(), want.state()) << seq;
    EXPECT_EQ(r->decision().rule(), want.rule()) << seq;
    EXPECT_EQ(r->decision().action(), want.action()) << seq;
    EXPECT_EQ(r->decision().aim(), want.aim()) << seq;
    // Both replicas agree on where the robot is.
    EXPECT_EQ(on_a->GetRobot(session->id(), "shared")->seq(), seq);
    EXPECT_EQ(on_b->GetRobot(session->id(), "shared")->seq(), seq);
  }

  // Racing writers on both replicas: each update is applied exactly once.
  create.set_robot_id("contested");
  ASSERT_TRUE(on_a->CreateRobot(create).ok());
  const std::vector<std::string> path = {"x=1,y=1,battery=3", "x=0,y=1,battery=2",
                                         "x=0,y=0,battery=1"};
  std::atomic<int> applied{0};
  std::vector<std::thread> racers;
  for (int t = 0; t < 4; ++t) {
    racers.emplace_back([&, t] {
      client::Client& replica = t % 2 == 0 ? *on_a : *on_b;
      for (size_t i = 0; i < path.size(); ++i) {
        v1::GetActionRequest u;
        u.set_session_id(session->id());
        u.set_robot_id("contested");
        u.set_seq(i + 1);
        u.set_state(path[i]);
        for (int attempt = 0; attempt < 500; ++attempt) {
          absl::StatusOr<v1::ActionResponse> r = replica.GetAction(u);
          if (r.ok()) {
            if (!r->replayed()) ++applied;
            break;
          }
          const std::string reason = rpc::ReasonOf(r.status());
          if (reason == "STALE_SEQUENCE") break;
          if (reason != "SKIPPED_SEQUENCE") {
            ADD_FAILURE() << r.status();
            break;
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
      }
    });
  }
  for (std::thread& t : racers) t.join();
  EXPECT_EQ(applied.load(), 3);
  EXPECT_EQ(on_b->GetRobot(session->id(), "contested")->seq(), 3u);

  // Replica A dies; the robot goes on through B from where A left it.
  (*a)->Signal(SIGKILL);
  ASSERT_TRUE((*a)->Wait().ok());
  v1::GetActionRequest u;
  u.set_session_id(session->id());
  u.set_robot_id("contested");
  u.set_seq(4);
  u.set_state("x=0,y=1,battery=0");
  absl::StatusOr<v1::ActionResponse> after = on_b->GetAction(u);
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_EQ(after->seq(), 4u);
  // Deleting through B is seen by everyone sharing the store.
  ASSERT_TRUE(on_b->DeleteSession(session->id()).ok());
  auto store = server::OpenSessionStore(redis.url()).value();
  EXPECT_EQ(store->LoadSession(session->id()).status().code(),
            absl::StatusCode::kNotFound);
}

// What one replica does is what every replica answers: lists come from the store,
// and a session deleted through one replica is gone on the others, even on one that
// holds it in memory.
TEST(RedisReplicasTest, EveryReplicaAnswersWhatTheStoreHolds) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  auto a = ServerProcess::Start(MakeTempDir("truth-a"), {"--store=" + redis.url()});
  ASSERT_TRUE(a.ok()) << a.status();
  auto b = ServerProcess::Start(MakeTempDir("truth-b"), {"--store=" + redis.url()});
  ASSERT_TRUE(b.ok()) << b.status();
  auto on_a = (*a)->Connect().value();
  auto on_b = (*b)->Connect().value();
  absl::StatusOr<v1::Session> session =
      on_a->CreateSession(RunningExampleRequest("po1.pref"));
  ASSERT_TRUE(session.ok()) << session.status();
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("r1");
  create.set_state("x=2,y=1,battery=4");
  ASSERT_TRUE(on_a->CreateRobot(create).ok());

  // B never touched the session: its list still shows it, with its robot.
  absl::StatusOr<std::vector<v1::Session>> listed = on_b->ListSessions();
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_EQ((*listed)[0].id(), session->id());
  EXPECT_EQ((*listed)[0].robots(), 1);
  // B adopts it; a robot added through A afterwards is listed by B too.
  ASSERT_TRUE(on_b->GetSession(session->id()).ok());
  create.set_robot_id("r2");
  ASSERT_TRUE(on_a->CreateRobot(create).ok());
  absl::StatusOr<std::vector<v1::Robot>> robots = on_b->ListRobots(session->id());
  ASSERT_TRUE(robots.ok()) << robots.status();
  ASSERT_EQ(robots->size(), 2u);
  EXPECT_EQ((*robots)[0].robot_id(), "r1");
  EXPECT_EQ((*robots)[1].robot_id(), "r2");
  ASSERT_EQ(on_b->GetServerStatus()->sessions(), 1u);

  // A moves r1; B, which holds r1 at its old seq, gets a batch with that same update
  // (a client resending after a failover), the next one, and one of r2. B's batch
  // commit loses its compare-and-set, so B decides the batch update by update: the
  // first is a replay of A's answer, the others apply.
  v1::GetActionRequest step1;
  step1.set_session_id(session->id());
  step1.set_robot_id("r1");
  step1.set_seq(1);
  step1.set_state("x=1,y=1,battery=3");
  step1.set_action("west");
  absl::StatusOr<v1::ActionResponse> on_a_step = on_a->GetAction(step1);
  ASSERT_TRUE(on_a_step.ok()) << on_a_step.status();
  auto batch_update = [&](const std::string& robot, uint64_t seq,
                          const std::string& state) {
    v1::RobotUpdate u;
    u.set_session_id(session->id());
    u.set_robot_id(robot);
    u.set_seq(seq);
    u.set_state(state);
    u.set_action("west");
    return u;
  };
  v1::RobotUpdateBatch batch;
  *batch.add_updates() = batch_update("r1", 1, "x=1,y=1,battery=3");
  *batch.add_updates() = batch_update("r1", 2, "x=0,y=1,battery=2");
  *batch.add_updates() = batch_update("r2", 1, "x=1,y=1,battery=3");
  auto stream = on_b->OpenActionBatchStream(session->id());
  ASSERT_TRUE(stream->Send(batch));
  v1::ActionBatch answer;
  ASSERT_TRUE(stream->Read(answer));
  EXPECT_TRUE(stream->Finish().ok());
  ASSERT_EQ(answer.results_size(), 3);
  for (const v1::StreamActionsResponse& r : answer.results()) {
    ASSERT_TRUE(r.has_action())
        << r.robot_id() << " " << r.seq() << ": " << r.error().message();
  }
  EXPECT_TRUE(answer.results(0).action().replayed());
  EXPECT_EQ(answer.results(0).action().decision().SerializeAsString(),
            on_a_step->decision().SerializeAsString());
  EXPECT_FALSE(answer.results(1).action().replayed());
  EXPECT_EQ(answer.results(1).action().decision().state(), "(x=0,y=1,battery=2)");
  EXPECT_FALSE(answer.results(2).action().replayed());
  EXPECT_EQ(on_a->GetRobot(session->id(), "r1")->seq(), 2u);
  EXPECT_EQ(on_a->GetRobot(session->id(), "r2")->seq(), 1u);

  // A robot is deleted through whichever replica is asked: r3, created through A and
  // never touched by B, is deleted through B, and r1, which both replicas hold in
  // memory, through A. Neither replica lists or finds them afterwards.
  create.set_robot_id("r3");
  ASSERT_TRUE(on_a->CreateRobot(create).ok());
  EXPECT_TRUE(on_b->DeleteRobot(session->id(), "r3").ok());
  EXPECT_TRUE(on_a->DeleteRobot(session->id(), "r1").ok());
  for (client::Client* replica : {on_a.get(), on_b.get()}) {
    for (const char* gone : {"r1", "r3"}) {
      EXPECT_EQ(rpc::ReasonOf(replica->GetRobot(session->id(), gone).status()),
                "ROBOT_NOT_FOUND")
          << gone;
      EXPECT_EQ(rpc::ReasonOf(replica->DeleteRobot(session->id(), gone)),
                "ROBOT_NOT_FOUND")
          << gone;
    }
    absl::StatusOr<std::vector<v1::Robot>> left = replica->ListRobots(session->id());
    ASSERT_TRUE(left.ok()) << left.status();
    ASSERT_EQ(left->size(), 1u);
    EXPECT_EQ((*left)[0].robot_id(), "r2");
  }

  // Deleted through A: gone on B, which held it in memory.
  ASSERT_TRUE(on_a->DeleteSession(session->id()).ok());
  EXPECT_EQ(on_b->GetSession(session->id()).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(on_b->GetServerStatus()->sessions(), 0u);
  listed = on_b->ListSessions();
  ASSERT_TRUE(listed.ok()) << listed.status();
  EXPECT_TRUE(listed->empty());
  v1::GetActionRequest stateless;
  stateless.set_session_id(session->id());
  stateless.set_state("x=2,y=1,battery=4");
  EXPECT_EQ(on_b->GetAction(stateless).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(on_b->ListRobots(session->id()).status().code(), absl::StatusCode::kNotFound);
}

// A listing's pages may come from any replica: a token says where the listing goes on,
// not who made it, and each page reads the store's robots as they are then.
TEST(RedisReplicasTest, PagesOfAListingComeFromAnyReplica) {
  RedisProcess redis;
  ASSERT_TRUE(redis.ready());
  auto a = ServerProcess::Start(MakeTempDir("pages-a"), {"--store=" + redis.url()});
  ASSERT_TRUE(a.ok()) << a.status();
  auto b = ServerProcess::Start(MakeTempDir("pages-b"), {"--store=" + redis.url()});
  ASSERT_TRUE(b.ok()) << b.status();
  auto on_a = (*a)->Connect().value();
  auto on_b = (*b)->Connect().value();
  absl::StatusOr<v1::Session> session = on_a->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  std::vector<std::string> ids;
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_state("x=2,y=1,battery=4");
  for (int i = 10; i < 35; ++i) {
    create.set_robot_id(absl::StrCat("r", i));
    ASSERT_TRUE(on_a->CreateRobot(create).ok()) << i;
    ids.push_back(create.robot_id());
  }
  std::vector<std::string> listed;
  std::string token;
  int pages = 0;
  do {
    client::Client& replica = pages % 2 == 0 ? *on_a : *on_b;
    absl::StatusOr<v1::ListRobotsResponse> page =
        replica.ListRobotsPage(session->id(), 4, token);
    ASSERT_TRUE(page.ok()) << page.status();
    ASSERT_LE(page->robots_size(), 4);
    for (const v1::Robot& r : page->robots()) listed.push_back(r.robot_id());
    if (pages == 1) {  // added through B ahead of the listing: the next pages show it
      create.set_robot_id("r99");
      ASSERT_TRUE(on_b->CreateRobot(create).ok());
      ids.push_back("r99");
    }
    token = page->next_page_token();
    ++pages;
  } while (!token.empty() && pages < 20);
  EXPECT_EQ(listed, ids);
  EXPECT_EQ(pages, 7);
}

}  // namespace
}  // namespace opportune::testing
