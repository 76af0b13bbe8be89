// Scale-out on loopback, as the test suite runs it (tests/server/local_cluster.h):
// redis-server, three replicas on the shared Redis store, nginx routing gRPC by the
// session header with consistent hashing (deploy/nginx/opportune.conf). A fleet
// streams updates through the proxy; one replica is killed with kill -9 mid-stream;
// clients reconnect through the proxy, resume from GetRobot's seq and go on. At the end
// every session and robot exists, every robot is at its last update, every answer matched
// the local executor (so none was lost or applied twice), and the errors clients saw are
// counted.
#include <signal.h>

#include <atomic>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "server/decision_proto.h"
#include "tests/server/local_cluster.h"

namespace opportune::testing {
namespace {

constexpr int kSessions = 3;
constexpr int kRobotsPerSession = 4;
constexpr uint64_t kSteps = 40;

struct FleetRun {
  std::string session;
  std::vector<std::string> robots;
  std::vector<std::vector<v1::RobotUpdate>> updates;  // per robot, seq i + 1 at [i]
  std::vector<std::vector<v1::Decision>> expected;
};

TEST(FailoverTest, AReplicaKilledMidStreamLosesNothing) {
  absl::StatusOr<std::unique_ptr<LocalCluster>> cluster = LocalCluster::Start(3);
  ASSERT_TRUE(cluster.ok()) << cluster.status();
  std::vector<std::unique_ptr<ServerProcess>>& replicas = (*cluster)->replicas();
  const client::ClientOptions options = (*cluster)->ProxyOptions();
  auto client = client::Client::Connect(options).value();

  // Sessions and robots, with the trajectories a local executor decides.
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  std::vector<FleetRun> runs(kSessions);
  std::mt19937_64 rng(17);
  for (FleetRun& run : runs) {
    absl::StatusOr<v1::Session> s =
        client->CreateSession(RunningExampleRequest("po2.pref"));
    ASSERT_TRUE(s.ok()) << s.status();
    run.session = s->id();
    for (int r = 0; r < kRobotsPerSession; ++r) {
      const std::string id = absl::StrCat("robot-", r);
      const mdp::StateIndex start = mdp::StateIndex(rng() % m.num_states());
      v1::CreateRobotRequest create;
      create.set_session_id(run.session);
      create.set_robot_id(id);
      create.set_state(m.StateName(start));
      ASSERT_TRUE(client->CreateRobot(create).ok());
      planning::Executor local(plan, planning::Mode::kAlmostSureOnly);
      planning::Decision d = local.Start(start).value();
      run.robots.push_back(id);
      run.updates.emplace_back();
      run.expected.emplace_back();
      for (uint64_t seq = 1; seq <= kSteps; ++seq) {
        const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
        const mdp::StateIndex next =
            m.successor(m.transition_begin(c) +
                        rng() % (m.transition_end(c) - m.transition_begin(c)));
        d = local.Observe(next, m.action(c)).value();
        v1::RobotUpdate u;
        u.set_session_id(run.session);
        u.set_robot_id(id);
        u.set_seq(seq);
        u.set_state(m.StateName(next));
        u.set_action(m.action(c));
        run.updates.back().push_back(u);
        run.expected.back().push_back(server::DecisionToProto(*plan, d));
      }
    }
  }

  // One client thread per session: stream one step of every robot at a time; on a
  // broken stream reconnect through the proxy and resume from GetRobot.
  std::atomic<int> errors{0}, mismatches{0}, progress{0};
  std::vector<std::thread> fleet;
  for (const FleetRun& run : runs) {
    fleet.emplace_back([&, &run = run] {
      auto c = client::Client::Connect(options).value();
      std::vector<uint64_t> next(run.robots.size(), 1);
      std::unique_ptr<client::ActionStream> stream = c->OpenActionStream(run.session);
      for (int guard = 0; guard < 2000; ++guard) {
        bool done = true;
        for (uint64_t n : next) done = done && n > kSteps;
        if (done) break;
        bool broken = false;
        for (size_t r = 0; r < run.robots.size() && !broken; ++r) {
          if (next[r] <= kSteps) broken = !stream->Send(run.updates[r][next[r] - 1]);
        }
        for (size_t r = 0; r < run.robots.size() && !broken; ++r) {
          if (next[r] > kSteps) continue;
          v1::StreamActionsResponse resp;
          if (!stream->Read(resp)) {
            broken = true;
            break;
          }
          if (resp.has_error()) {
            ++errors;  // e.g. the replica went down between read and write
            continue;
          }
          const v1::Decision& want = run.expected[r][next[r] - 1];
          if (resp.action().decision().state() != want.state() ||
              resp.action().decision().action() != want.action() ||
              resp.action().decision().rule() != want.rule()) {
            ++mismatches;
          }
          ++next[r];
          ++progress;
        }
        if (!broken) continue;
        ++errors;
        stream->Cancel();
        stream->Finish().IgnoreError();
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        for (size_t r = 0; r < run.robots.size(); ++r) {  // where did the server get?
          absl::StatusOr<v1::Robot> robot = c->GetRobot(run.session, run.robots[r]);
          for (int attempt = 0; !robot.ok() && attempt < 300; ++attempt) {  // 30 s
            ++errors;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            robot = c->GetRobot(run.session, run.robots[r]);
          }
          if (!robot.ok()) {  // no replica answers: fail instead of waiting forever
            ADD_FAILURE() << "no replica answers for " << run.robots[r] << ": "
                          << robot.status();
            stream->Cancel();
            stream->Finish().IgnoreError();
            return;
          }
          next[r] = robot->seq() + 1;
        }
        stream = c->OpenActionStream(run.session);
      }
      stream->Finish().IgnoreError();
    });
  }
  // Kill a replica that is serving streams, once the fleet is under way.
  while (progress.load() < kSessions * kRobotsPerSession * 5) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const int victim = (*cluster)->ReplicaServingStreams();
  ASSERT_GE(victim, 0);
  replicas[size_t(victim)]->Signal(SIGKILL);
  ASSERT_TRUE(replicas[size_t(victim)]->Wait().ok());
  for (std::thread& t : fleet) t.join();

  std::cout << "failover: " << errors.load() << " errors seen by clients, "
            << progress.load() << " acknowledged updates\n";
  EXPECT_EQ(mismatches.load(), 0);
  EXPECT_GE(errors.load(), 1);    // the kill was felt by the clients it served
  EXPECT_LE(errors.load(), 200);  // and bounded by the failover window
  for (const FleetRun& run : runs) {
    absl::StatusOr<v1::Session> s = client->GetSession(run.session);
    ASSERT_TRUE(s.ok()) << s.status();
    for (size_t r = 0; r < run.robots.size(); ++r) {
      absl::StatusOr<v1::Robot> robot = client->GetRobot(run.session, run.robots[r]);
      ASSERT_TRUE(robot.ok()) << robot.status();
      EXPECT_EQ(robot->seq(), kSteps) << run.session << " " << run.robots[r];
      EXPECT_EQ(robot->decision().state(), run.expected[r].back().state());
    }
  }
}

}  // namespace
}  // namespace opportune::testing
