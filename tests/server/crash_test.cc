// kill -9 during a stream: after a restart on the same store every session and robot
// is back, no acknowledged update is lost, and each robot continues exactly as an
// uninterrupted run would (the executor is restored, not re-planned from scratch).
// Then twenty kill -9 in a row during a fleet that goes on through them (batches,
// unary updates and a stream, every update resent until answered OK), on SQLite and
// on a durable Redis: afterwards every acknowledged update is there, once.
#include <signal.h>

#include <atomic>
#include <iostream>
#include <map>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "server/decision_proto.h"
#include "tests/server/durable_redis.h"
#include "tests/server/fault_fleet.h"
#include "tests/server/server_process.h"
#include "tests/support/running_example.h"

namespace opportune::testing {
namespace {

constexpr int kRobots = 4;
constexpr uint64_t kSteps = 150;

struct Trajectory {
  std::string robot;
  std::vector<v1::RobotUpdate> updates;  // updates[i] has seq i + 1
  std::vector<v1::Decision> decisions;   // the decision after updates[i]
};

std::vector<Trajectory> Trajectories(const std::string& session) {
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  std::vector<Trajectory> out;
  std::mt19937_64 rng(11);
  for (int r = 0; r < kRobots; ++r) {
    Trajectory t;
    t.robot = absl::StrCat("robot-", r);
    planning::Executor local(plan, planning::Mode::kAllowPositive);
    mdp::StateIndex s = m.initial_states().front();
    planning::Decision d = local.Start(s).value();
    for (uint64_t seq = 1; seq <= kSteps; ++seq) {
      const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
      s = m.successor(m.transition_begin(c) +
                      rng() % (m.transition_end(c) - m.transition_begin(c)));
      d = local.Observe(s, m.action(c)).value();
      v1::RobotUpdate u;
      u.set_session_id(session);
      u.set_robot_id(t.robot);
      u.set_seq(seq);
      u.set_state(m.StateName(s));
      u.set_action(m.action(c));
      t.updates.push_back(u);
      t.decisions.push_back(server::DecisionToProto(*plan, d));
    }
    out.push_back(std::move(t));
  }
  return out;
}

void ExpectSame(const v1::Decision& got, const v1::Decision& want,
                const std::string& where) {
  EXPECT_EQ(got.state(), want.state()) << where;
  EXPECT_EQ(got.rule(), want.rule()) << where;
  EXPECT_EQ(got.action(), want.action()) << where;
  EXPECT_EQ(got.aim(), want.aim()) << where;
  EXPECT_EQ(got.automaton_state(), want.automaton_state()) << where;
  EXPECT_EQ(got.explanation(), want.explanation()) << where;
}

// The same on both action streams: one update per message, or one batch per step of
// the whole fleet (StreamActionBatches).
class CrashTest : public ::testing::TestWithParam<bool> {};

TEST_P(CrashTest, KillDuringAStreamLosesNoAcknowledgedUpdate) {
  const bool batched = GetParam();
  const std::string dir = MakeTempDir("crash");
  const std::vector<std::string> args = {"--store=sqlite:" + dir + "/store.db"};
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(dir, args);
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = (*server)->Connect().value();
  v1::CreateSessionRequest request = RunningExampleRequest("po2.pref");
  request.mutable_options()->set_mode(v1::MODE_ALLOW_POSITIVE);
  absl::StatusOr<v1::Session> session = client->CreateSession(request);
  ASSERT_TRUE(session.ok()) << session.status();
  const std::vector<Trajectory> runs = Trajectories(session->id());
  for (const Trajectory& t : runs) {
    v1::CreateRobotRequest create;
    create.set_session_id(session->id());
    create.set_robot_id(t.robot);
    create.set_state("x=2,y=1,battery=4");
    ASSERT_TRUE(client->CreateRobot(create).ok());
  }

  // Stream every robot's updates round-robin; acknowledge as answers come back; kill
  // the server after 10 acknowledgements (robots still moving), updates in flight.
  std::map<std::string, uint64_t> acked, sent;
  if (batched) {
    std::unique_ptr<client::ActionBatchStream> stream =
        client->OpenActionBatchStream(session->id());
    absl::Mutex mu;
    std::thread writer([&] {
      for (uint64_t i = 0; i < kSteps; ++i) {
        v1::RobotUpdateBatch batch;
        for (const Trajectory& t : runs) *batch.add_updates() = t.updates[i];
        if (!stream->Send(batch)) return;
        absl::MutexLock lock(&mu);
        for (const Trajectory& t : runs) sent[t.robot] = i + 1;
      }
    });
    v1::ActionBatch answer;
    int acknowledged = 0;
    while (stream->Read(answer)) {
      ASSERT_FALSE(answer.has_error()) << answer.error().message();
      for (const v1::StreamActionsResponse& r : answer.results()) {
        ASSERT_TRUE(r.has_action()) << r.error().message();
        acked[r.robot_id()] = r.seq();
        if (++acknowledged == 10) (*server)->Signal(SIGKILL);
      }
    }
    writer.join();
    EXPECT_FALSE(stream->Finish().ok());
    EXPECT_GE(acknowledged, 10);
  } else {
    std::unique_ptr<client::ActionStream> stream =
        client->OpenActionStream(session->id());
    absl::Mutex mu;
    std::thread writer([&] {
      for (uint64_t i = 0; i < kSteps; ++i) {
        for (const Trajectory& t : runs) {
          if (!stream->Send(t.updates[i])) return;
          absl::MutexLock lock(&mu);
          sent[t.robot] = i + 1;
        }
      }
    });
    v1::StreamActionsResponse r;
    int acknowledged = 0;
    while (stream->Read(r)) {
      ASSERT_TRUE(r.has_action()) << r.error().message();
      acked[r.robot_id()] = r.seq();
      if (++acknowledged == 10) (*server)->Signal(SIGKILL);
    }
    writer.join();
    EXPECT_FALSE(stream->Finish().ok());
    EXPECT_GE(acknowledged, 10);
  }
  absl::StatusOr<int> died = (*server)->Wait();
  ASSERT_TRUE(died.ok());
  EXPECT_EQ(*died, -SIGKILL);

  server = ServerProcess::Start(dir, args);
  ASSERT_TRUE(server.ok()) << server.status();
  client = (*server)->Connect().value();
  absl::StatusOr<std::vector<v1::Session>> sessions = client->ListSessions();
  ASSERT_TRUE(sessions.ok());
  ASSERT_EQ(sessions->size(), 1u);
  EXPECT_EQ((*sessions)[0].id(), session->id());
  EXPECT_EQ((*sessions)[0].robots(), kRobots);
  EXPECT_FALSE((*sessions)[0].solved());  // rebuilt on demand

  std::unique_ptr<client::ActionStream> stream = client->OpenActionStream(session->id());
  std::map<std::string, uint64_t> resumed_at;
  for (const Trajectory& t : runs) {
    absl::StatusOr<v1::Robot> robot = client->GetRobot(session->id(), t.robot);
    ASSERT_TRUE(robot.ok()) << robot.status();
    EXPECT_GE(robot->seq(), acked[t.robot])
        << t.robot << ": an acknowledged update was lost";
    EXPECT_LE(robot->seq(), sent[t.robot]) << t.robot;
    if (robot->seq() > 0) {
      ExpectSame(robot->decision(), t.decisions[robot->seq() - 1], t.robot);
    }
    resumed_at[t.robot] = robot->seq();
  }
  // Continue every run to its end, one robot after another, checking each answer.
  for (const Trajectory& t : runs) {
    for (uint64_t seq = resumed_at[t.robot] + 1; seq <= kSteps; ++seq) {
      ASSERT_TRUE(stream->Send(t.updates[seq - 1]));
      v1::StreamActionsResponse r;
      ASSERT_TRUE(stream->Read(r));
      ASSERT_TRUE(r.has_action())
          << t.robot << " seq " << seq << ": " << r.error().message();
      ExpectSame(r.action().decision(), t.decisions[seq - 1],
                 absl::StrCat(t.robot, " seq ", seq));
    }
  }
  EXPECT_TRUE(stream->Finish().ok());
  for (const Trajectory& t : runs) {
    EXPECT_EQ(client->GetRobot(session->id(), t.robot)->seq(), kSteps);
  }
  EXPECT_TRUE(client->GetSession(session->id())->solved());
}

INSTANTIATE_TEST_SUITE_P(Streams, CrashTest, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& info) {
                           return info.param ? "Batched" : "OneUpdatePerMessage";
                         });

// The store the server keeps its robots in: "Sqlite" (a file) or "Redis" (a private
// redis-server, appendonly yes and appendfsync always, which the kills do not touch).
class RepeatedCrashTest : public ::testing::TestWithParam<std::string> {};

TEST_P(RepeatedCrashTest, TwentyKillsDuringAFleetLoseNoAcknowledgedUpdate) {
  const std::string dir = MakeTempDir("crashes");
  std::unique_ptr<DurableRedis> redis;
  std::string store = "sqlite:" + dir + "/store.db";
  if (GetParam() == "Redis") {
    absl::StatusOr<std::unique_ptr<DurableRedis>> r = DurableRedis::Start(dir + "/redis");
    ASSERT_TRUE(r.ok()) << r.status();
    redis = *std::move(r);
    store = redis->url();
  }
  const std::vector<std::string> args = {"--store=" + store, "--log-level=info"};
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(dir, args);
  ASSERT_TRUE(server.ok()) << server.status();
  const int port = (*server)->port();  // every restart listens here again
  absl::StatusOr<FaultSetup> setup =
      SetUpFaultFleet((*server)->ClientOptionsFor(), 2000, /*seed=*/7);
  ASSERT_TRUE(setup.ok()) << setup.status();
  const client::ClientOptions& options = setup->options;

  FaultFleet fleet(options, setup->session, setup->robots, setup->paths,
                   std::chrono::milliseconds(20), std::chrono::seconds(90));
  fleet.Start();
  EXPECT_TRUE(fleet.WaitForProgress(3, std::chrono::seconds(10)))
      << "the fleet did not start";
  // Kills at seeded random moments of a running fleet, from this (the main) thread:
  // the servers it starts die with the thread that forked them.
  std::mt19937_64 rng(2027);
  for (int kill = 1; kill <= 20; ++kill) {
    std::this_thread::sleep_for(std::chrono::milliseconds(30 + rng() % 300));
    fleet.Note("server SIGKILL #" + std::to_string(kill));
    (*server)->Signal(SIGKILL);
    absl::StatusOr<int> died = (*server)->Wait();
    ASSERT_TRUE(died.ok()) << "kill #" << kill << ": " << died.status();
    EXPECT_EQ(*died, -SIGKILL) << "kill #" << kill;
    server = ServerProcess::Start(dir, args, port);
    for (int attempt = 0; attempt < 20 && !server.ok(); ++attempt) {  // the port, briefly
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      server = ServerProcess::Start(dir, args, port);
    }
    ASSERT_TRUE(server.ok()) << "restart #" << kill << ": " << server.status();
    fleet.Note("server restart #" + std::to_string(kill));
    // Every path goes on before the next kill: each kill meets a moving fleet.
    EXPECT_TRUE(fleet.WaitForProgress(1, std::chrono::seconds(15)))
        << "the fleet did not go on after restart #" << kill;
  }
  EXPECT_TRUE(fleet.WaitForProgress(3, std::chrono::seconds(15)));
  fleet.Stop();
  std::cout << GetParam() << " store, 20 server kills, what the clients saw:\n"
            << fleet.Summary();
  fleet.ExpectEveryAcknowledgedUpdateStored(*client::Client::Connect(options).value());
}

INSTANTIATE_TEST_SUITE_P(Stores, RepeatedCrashTest, ::testing::Values("Sqlite", "Redis"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace opportune::testing
