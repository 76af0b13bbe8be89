// Scale-out on loopback, as the test suite runs it: redis-server, three replicas on the
// shared Redis store, nginx routing gRPC by the session header with consistent hashing
// (deploy/nginx/opportune.conf, the shipped config). A fleet streams updates through
// the proxy; one replica is killed with kill -9 mid-stream; clients reconnect through
// the proxy, resume from GetRobot's seq and go on. At the end every session and robot
// exists, every robot is at its last update, every answer matched the local executor
// (so none was lost or applied twice), and the errors clients saw are counted.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/planning/executor.h"
#include "core/util/text_file.h"
#include "gtest/gtest.h"
#include "server/decision_proto.h"
#include "tests/server/server_process.h"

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
  const std::string dir = MakeTempDir("failover");
  const int redis_port = FreePort();
  ChildProcess redis({"redis-server", "--port", absl::StrCat(redis_port), "--bind",
                      "127.0.0.1", "--save", "", "--appendonly", "no"});
  ASSERT_TRUE(WaitForPort(redis_port)) << "redis-server did not listen";
  const std::string store = absl::StrCat("--store=redis://127.0.0.1:", redis_port);
  std::vector<std::unique_ptr<ServerProcess>> replicas;
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<std::unique_ptr<ServerProcess>> r;
    for (int attempt = 0; attempt < 50; ++attempt) {  // redis may still be starting
      r = ServerProcess::Start(MakeTempDir(absl::StrCat("replica", i)), {store});
      if (r.ok()) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_TRUE(r.ok()) << r.status();
    replicas.push_back(*std::move(r));
  }
  std::string upstreams;
  for (const auto& r : replicas) {
    absl::StrAppend(&upstreams, "server ", r->target(),
                    " max_fails=1 fail_timeout=2s;\n    ");
  }
  std::string conf;
  ASSERT_TRUE(
      ReadTextFile(absl::StrCat(OPPORTUNE_SOURCE_DIR, "/deploy/nginx/opportune.conf"),
                   conf)
          .ok());
  const int proxy_port = FreePort();
  conf = absl::StrReplaceAll(conf, {{"@DIR@", dir},
                                    {"@LISTEN@", absl::StrCat("127.0.0.1:", proxy_port)},
                                    {"@UPSTREAMS@", upstreams}});
  std::ofstream(dir + "/nginx.conf") << conf;
  ChildProcess nginx(
      {"nginx", "-p", dir, "-c", dir + "/nginx.conf", "-e", dir + "/nginx-stderr.log"});
  // Connect only once nginx listens: a channel that met a refused connection waits
  // out gRPC's reconnect backoff.
  ASSERT_TRUE(WaitForPort(proxy_port)) << "nginx did not listen";

  client::ClientOptions options;
  options.target = absl::StrCat("127.0.0.1:", proxy_port);
  options.deadline = std::chrono::milliseconds(10000);
  options.session_deadline = std::chrono::milliseconds(60000);
  auto client = client::Client::Connect(options).value();
  absl::StatusOr<v1::ServerStatus> up;
  for (int i = 0; i < 100 && !(up = client->GetServerStatus()).ok(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(up.ok()) << "the proxy did not come up: " << up.status();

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
          while (!robot.ok()) {
            ++errors;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            robot = c->GetRobot(run.session, run.robots[r]);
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
  int victim = 0;
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<std::string> metrics = replicas[size_t(i)]->ScrapeMetrics();
    if (metrics.ok() &&
        metrics->find("opportune_stream_updates_total{code=\"OK\"}") != std::string::npos)
      victim = i;
  }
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
