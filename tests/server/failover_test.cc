// Scale-out on loopback, as the test suite runs it (tests/server/local_cluster.h):
// redis-server, three replicas on the shared Redis store, nginx routing gRPC by the
// session header with consistent hashing (deploy/nginx/opportune.conf). A fleet
// streams updates through the proxy (tests/server/fleet_driver.h); one replica is
// killed with kill -9 mid-stream; clients reconnect through the proxy, resume from
// GetRobot's seq and go on. At the end every session and robot exists, every robot is
// at its last update, every answer matched the local executor (so none was lost or
// applied twice), and the errors clients saw are counted.
#include <signal.h>

#include <iostream>

#include "absl/strings/str_join.h"
#include "gtest/gtest.h"
#include "tests/server/fleet_driver.h"
#include "tests/server/local_cluster.h"

namespace opportune::testing {
namespace {

constexpr int kSessions = 3;
constexpr int kRobotsPerSession = 4;
constexpr uint64_t kFleetSteps = 40;

TEST(FailoverTest, AReplicaKilledMidStreamLosesNothing) {
  absl::StatusOr<std::unique_ptr<LocalCluster>> cluster = LocalCluster::Start(3);
  ASSERT_TRUE(cluster.ok()) << cluster.status();
  std::vector<std::unique_ptr<ServerProcess>>& replicas = (*cluster)->replicas();
  const client::ClientOptions options = (*cluster)->ProxyOptions();
  auto client = client::Client::Connect(options).value();

  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  std::vector<FleetRun> runs;
  for (int i = 0; i < kSessions; ++i) {
    absl::StatusOr<v1::Session> s =
        client->CreateSession(RunningExampleRequest("po2.pref"));
    ASSERT_TRUE(s.ok()) << s.status();
    runs.push_back(PlanFleetRun(plan, s->id(), kRobotsPerSession, kFleetSteps, 17 + i));
    ASSERT_TRUE(CreateFleetRobots(*client, runs.back()).ok());
  }
  // Kill a replica that is serving streams, once the fleet is under way.
  bool killed = false;
  const FleetOutcome outcome =
      DriveFleet(options, runs, kSessions * kRobotsPerSession * 5, [&] {
        const int victim = (*cluster)->ReplicaServingStreams();
        if (victim < 0) return;
        replicas[size_t(victim)]->Signal(SIGKILL);
        killed = replicas[size_t(victim)]->Wait().ok();
      });
  ASSERT_TRUE(killed) << "no replica was serving the fleet's streams";
  std::cout << "failover: " << outcome.errors << " errors seen by clients, "
            << outcome.acknowledged << " acknowledged updates\n";
  EXPECT_TRUE(outcome.failures.empty()) << absl::StrJoin(outcome.failures, "; ");
  EXPECT_EQ(outcome.mismatches, 0);
  EXPECT_GE(outcome.errors, 1);    // the kill was felt by the clients it served
  EXPECT_LE(outcome.errors, 200);  // and bounded by the failover window
  ExpectFleetFinished(*client, runs);
}

}  // namespace
}  // namespace opportune::testing
