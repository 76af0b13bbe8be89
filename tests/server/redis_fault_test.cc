// The Redis store failing under a fleet: one opportune-server on a private, durable
// redis-server (appendonly yes, appendfsync always: what Redis acknowledged survives
// its SIGKILL), eight robots of one session moving through StreamActionBatches
// (four robots, one batch of all four per round), GetAction (two) and StreamActions
// (two), each update resent with the same seq after any error until it is answered
// OK. Meanwhile Redis is killed with SIGKILL twice (restarted on the same port and
// files 1.5 s later) and stalled once (SIGSTOP for 2 s, then SIGCONT). Afterwards,
// quiet: every acknowledged update is in the store, once (tests/server/fault_fleet.h).
#include <iostream>
#include <thread>

#include "gtest/gtest.h"
#include "tests/server/durable_redis.h"
#include "tests/server/fault_fleet.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

constexpr uint64_t kFaultSteps = 2000;  // more than the fleet sends in its budget

TEST(RedisFaultTest, KillsAndAStallOfRedisLoseNoAcknowledgedUpdate) {
  const std::string dir = MakeTempDir("redis-faults");
  absl::StatusOr<std::unique_ptr<DurableRedis>> redis =
      DurableRedis::Start(dir + "/redis");
  ASSERT_TRUE(redis.ok()) << redis.status();
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=" + (*redis)->url(), "--log-level=info"});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<FaultSetup> setup =
      SetUpFaultFleet((*server)->ClientOptionsFor(), kFaultSteps, /*seed=*/41);
  ASSERT_TRUE(setup.ok()) << setup.status();
  const client::ClientOptions& options = setup->options;

  FaultFleet fleet(options, setup->session, setup->robots, setup->paths,
                   std::chrono::milliseconds(40), std::chrono::seconds(50));
  fleet.Start();
  EXPECT_TRUE(fleet.WaitForProgress(20, std::chrono::seconds(10)))
      << "the fleet did not start";
  // Faults, from this (the test's main) thread, which started Redis: its child dies
  // with the thread that forked it.
  for (int kill = 1; kill <= 2; ++kill) {
    fleet.Note("redis SIGKILL #" + std::to_string(kill));
    ASSERT_TRUE((*redis)->Kill().ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    absl::Status restarted = (*redis)->Restart();
    ASSERT_TRUE(restarted.ok()) << restarted;
    fleet.Note("redis restart #" + std::to_string(kill));
    EXPECT_TRUE(fleet.WaitForProgress(10, std::chrono::seconds(15)))
        << "the fleet did not go on after Redis came back (#" << kill << ")";
  }
  fleet.Note("redis SIGSTOP");
  (*redis)->Pause();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  (*redis)->Resume();
  fleet.Note("redis SIGCONT");
  EXPECT_TRUE(fleet.WaitForProgress(10, std::chrono::seconds(15)))
      << "the fleet did not go on after the stall";
  fleet.Stop();
  std::cout << "redis faults, what the clients saw:\n" << fleet.Summary();
  fleet.ExpectEveryAcknowledgedUpdateStored(*client::Client::Connect(options).value());
}

}  // namespace
}  // namespace opportune::testing
