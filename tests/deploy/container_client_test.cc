// The host's side of the container test (tests/deploy/container_test.sh, which starts,
// kills and stops the containers): the C++ client against a server in a container,
// through a published port on 127.0.0.1. Each test is one phase the script runs with
// --gtest_filter and these variables:
//   OPPORTUNE_TEST_SERVER  HOST:PORT of the container (or of the proxy)
//   OPPORTUNE_TEST_DIR     where phases leave files for the script and the next phase
//   OPPORTUNE_TEST_KILL    (the compose phase) a command that kills the replica that
//                          serves the fleet's streams
// Without them a phase fails: it is never skipped.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "tests/server/fleet_driver.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

constexpr int kRobots = 4;
constexpr uint64_t kSteps = 400;
constexpr uint64_t kSeed = 29;

std::string Env(const char* name) {
  const char* value = std::getenv(name);
  return value != nullptr ? value : "";
}

client::ClientOptions Options() {
  client::ClientOptions options;
  options.target = Env("OPPORTUNE_TEST_SERVER");
  return options;
}

std::unique_ptr<client::Client> Connect() {
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(Options());
  EXPECT_TRUE(c.ok()) << c.status();
  return c.ok() ? *std::move(c) : nullptr;
}

class ContainerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(Env("OPPORTUNE_TEST_SERVER").empty())
        << "run by tests/deploy/container_test.sh (OPPORTUNE_TEST_SERVER is not set)";
    ASSERT_FALSE(Env("OPPORTUNE_TEST_DIR").empty()) << "OPPORTUNE_TEST_DIR is not set";
    client_ = Connect();
    ASSERT_NE(client_, nullptr);
  }
  std::string File(const std::string& name) const {
    return Env("OPPORTUNE_TEST_DIR") + "/" + name;
  }
  std::unique_ptr<client::Client> client_;
};

// Every state, both modes, both specifications: the container's answer is the offline
// planner's, field for field.
TEST_F(ContainerTest, PlansTheRunningExampleLikeTheOfflinePlanner) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    absl::StatusOr<v1::Session> session =
        client_->CreateSession(RunningExampleRequest(spec));
    ASSERT_TRUE(session.ok()) << session.status();
    const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan(spec);
    for (planning::Mode mode :
         {planning::Mode::kAlmostSureOnly, planning::Mode::kAllowPositive}) {
      for (mdp::StateIndex s = 0; s < plan->model().num_states(); ++s) {
        planning::Executor executor(plan, mode);
        const v1::Decision want =
            server::DecisionToProto(*plan, executor.Start(s).value());
        v1::GetActionRequest request;
        request.set_session_id(session->id());
        request.set_state(plan->model().StateName(s));
        request.set_mode(mode == planning::Mode::kAllowPositive
                             ? v1::MODE_ALLOW_POSITIVE
                             : v1::MODE_ALMOST_SURE_ONLY);
        absl::StatusOr<v1::ActionResponse> got = client_->GetAction(request);
        ASSERT_TRUE(got.ok()) << got.status();
        ASSERT_EQ(got->decision().SerializeAsString(), want.SerializeAsString())
            << spec << " at " << request.state() << ": got "
            << got->decision().ShortDebugString() << ", want " << want.ShortDebugString();
      }
    }
  }
}

// Phase 1 of persistence: a fleet streams; every acknowledged update is written to the
// ledger as it arrives; after a while the file `streaming` tells the script to kill
// the container (SIGKILL) while updates are in flight. Ends when the stream breaks.
TEST_F(ContainerTest, StreamsAFleetAndRecordsWhatWasAcknowledged) {
  absl::StatusOr<v1::Session> session = client_->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  const FleetRun run =
      PlanFleetRun(RunningExamplePlan("po1.pref"), session->id(), kRobots, kSteps, kSeed);
  ASSERT_TRUE(CreateFleetRobots(*client_, run).ok());
  std::unique_ptr<client::ActionStream> stream = client_->OpenActionStream(run.session);
  std::ofstream ledger(File("ledger"));
  ledger << run.session << "\n" << std::flush;
  uint64_t acknowledged = 0;
  bool broken = false;
  for (uint64_t seq = 1; seq <= kSteps && !broken; ++seq) {
    for (const FleetRobot& robot : run.robots)
      broken = broken || !stream->Send(robot.updates[seq - 1]);
    for (size_t r = 0; r < run.robots.size() && !broken; ++r) {
      v1::StreamActionsResponse response;
      if (!stream->Read(response)) {
        broken = true;
        break;
      }
      ASSERT_TRUE(response.has_action()) << response.error().message();
      ASSERT_EQ(response.action().decision().SerializeAsString(),
                run.robots[r].expected[seq - 1].SerializeAsString());
      ledger << run.robots[r].id << " " << seq << "\n" << std::flush;
      ++acknowledged;
    }
    if (acknowledged == 40) std::ofstream(File("streaming")) << "go\n";
    if (acknowledged >= 40) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(broken) << "the container was not killed while the fleet streamed";
  std::cout << acknowledged << " updates acknowledged before the kill\n";
}

// Phase 2, in a new container on the same volume: every acknowledged update is there,
// none applied twice (each robot is at its last acknowledged update, or one after it
// if that one was applied but its answer lost), and the fleet goes on to its end.
TEST_F(ContainerTest, AFreshContainerOnTheVolumeHasEverythingAcknowledged) {
  std::ifstream ledger(File("ledger"));
  std::string session;
  ASSERT_TRUE(std::getline(ledger, session)) << "no ledger from phase 1";
  std::map<std::string, uint64_t> acknowledged;
  std::string robot;
  uint64_t seq = 0;
  while (ledger >> robot >> seq) acknowledged[robot] = seq;
  ASSERT_FALSE(acknowledged.empty());
  const FleetRun run =
      PlanFleetRun(RunningExamplePlan("po1.pref"), session, kRobots, kSteps, kSeed);
  std::vector<FleetRun> runs = {run};
  for (const FleetRobot& r : run.robots) {
    absl::StatusOr<v1::Robot> got = client_->GetRobot(session, r.id);
    ASSERT_TRUE(got.ok()) << got.status();
    const uint64_t acked = acknowledged[r.id];
    EXPECT_GE(got->seq(), acked) << r.id << ": an acknowledged update was lost";
    EXPECT_LE(got->seq(), acked + 1) << r.id << ": more than the update in flight";
    ASSERT_GE(got->seq(), 1u);
    EXPECT_EQ(got->decision().SerializeAsString(),
              r.expected[got->seq() - 1].SerializeAsString())
        << r.id << " at seq " << got->seq();
  }
  const FleetOutcome outcome = DriveFleet(Options(), runs, 0, nullptr);
  EXPECT_TRUE(outcome.failures.empty()) << absl::StrJoin(outcome.failures, "; ");
  EXPECT_EQ(outcome.mismatches, 0);
  ExpectFleetFinished(*client_, runs);
}

// The drain: the file `streaming` tells the script to `podman stop` the container
// while this stream is open; the stream then ends UNAVAILABLE with reason DRAINING
// (or, if the server's drain closed it between two updates, the next call is refused
// the same way).
TEST_F(ContainerTest, AStopDrainsTheOpenStreams) {
  absl::StatusOr<v1::Session> session = client_->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  const FleetRun run =
      PlanFleetRun(RunningExamplePlan("po1.pref"), session->id(), 1, kSteps, kSeed);
  ASSERT_TRUE(CreateFleetRobots(*client_, run).ok());
  std::unique_ptr<client::ActionStream> stream = client_->OpenActionStream(run.session);
  absl::Status end = absl::OkStatus();
  uint64_t seq = 1;
  for (; seq <= kSteps; ++seq) {
    if (!stream->Send(run.robots[0].updates[seq - 1])) break;
    v1::StreamActionsResponse response;
    if (!stream->Read(response)) break;
    if (response.has_error()) {
      end = rpc::FromRpcStatus(response.error());
      break;
    }
    if (seq == 5) std::ofstream(File("streaming")) << "go\n";
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_LE(seq, kSteps) << "the stream was not drained";
  if (end.ok()) end = stream->Finish();
  EXPECT_EQ(end.code(), absl::StatusCode::kUnavailable) << end;
  EXPECT_EQ(rpc::ReasonOf(end), "DRAINING") << end;
}

// The compose stack: a fleet of three sessions streams through nginx; once it is under
// way, the replica serving its streams is killed; the fleet resumes through the proxy
// and ends with every update applied once.
TEST_F(ContainerTest, AFleetThroughTheProxyOutlivesAKilledReplica) {
  const std::string kill = Env("OPPORTUNE_TEST_KILL");
  ASSERT_FALSE(kill.empty()) << "OPPORTUNE_TEST_KILL is not set";
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  std::vector<FleetRun> runs;
  for (int i = 0; i < 3; ++i) {
    absl::StatusOr<v1::Session> s =
        client_->CreateSession(RunningExampleRequest("po2.pref"));
    ASSERT_TRUE(s.ok()) << s.status();
    runs.push_back(PlanFleetRun(plan, s->id(), kRobots, 200, kSeed + uint64_t(i)));
    ASSERT_TRUE(CreateFleetRobots(*client_, runs.back()).ok());
  }
  int killed = -1;
  const FleetOutcome outcome = DriveFleet(Options(), runs, 3 * kRobots * 5,
                                          [&] { killed = std::system(kill.c_str()); });
  EXPECT_EQ(killed, 0) << "`" << kill << "` failed";
  std::cout << "compose failover: " << outcome.errors << " errors seen by clients, "
            << outcome.acknowledged << " acknowledged updates\n";
  EXPECT_TRUE(outcome.failures.empty()) << absl::StrJoin(outcome.failures, "; ");
  EXPECT_EQ(outcome.mismatches, 0);
  EXPECT_GE(outcome.errors, 1);  // the kill was felt
  ExpectFleetFinished(*client_, runs);
}

}  // namespace
}  // namespace opportune::testing
