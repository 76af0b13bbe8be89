// Bursts of unary calls against a server whose call threads are all waiting on the
// store. gRPC's synchronous pool refused every call beyond its threads at once
// (RESOURCE_EXHAUSTED "Server Threadpool Exhausted"): a fleet creating its robots
// together against a store that was slow for a moment (a disk syncing, Redis
// stalled) saw part of them refused by a healthy server. The calls now queue for the
// call threads, and only a queue beyond --max-queued-calls is refused, with
// TOO_MANY_CALLS and the limits in its details.
#include <chrono>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "tests/server/durable_redis.h"
#include "tests/server/server_process.h"

// A namespace of its own: server_test is compiled as one unit.
namespace opportune::testing::call_queue {
namespace {

using C = absl::StatusCode;

// `count` CreateRobot calls at once (a thread each, one connection), each with a
// deadline of `deadline`; their statuses in the order of the robots' names.
std::vector<absl::Status> CreateRobotsAtOnce(v1::Planner::Stub& stub,
                                             const std::string& session, int count,
                                             std::chrono::seconds deadline) {
  std::vector<absl::Status> statuses(static_cast<size_t>(count));
  std::vector<std::thread> callers;
  for (int i = 0; i < count; ++i) {
    callers.emplace_back([&, i] {
      v1::CreateRobotRequest request;
      request.set_session_id(session);
      request.set_robot_id(absl::StrCat("burst-", i));
      request.set_state("x=2,y=3,battery=3");
      v1::Robot robot;
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + deadline);
      statuses[size_t(i)] =
          rpc::FromGrpcStatus(stub.CreateRobot(&context, request, &robot));
    });
  }
  for (std::thread& t : callers) t.join();
  return statuses;
}

std::string Tally(const std::vector<absl::Status>& statuses) {
  std::map<std::string, int> counts;
  for (const absl::Status& s : statuses) {
    ++counts[s.ok() ? std::string("OK")
                    : absl::StrCat(absl::StatusCodeToString(s.code()), " [",
                                   rpc::ReasonOf(s), "] ", s.message())];
  }
  std::string out;
  for (const auto& [what, n] : counts) absl::StrAppend(&out, n, " x ", what, "\n");
  return out;
}

struct StalledStore {
  std::unique_ptr<DurableRedis> redis;
  std::unique_ptr<ServerProcess> server;
  std::string session;
};

// A server on a private Redis with these flags, and a session of the running example.
absl::StatusOr<StalledStore> Start(const std::string& name,
                                   std::vector<std::string> flags) {
  StalledStore out;
  const std::string dir = MakeTempDir(name);
  absl::StatusOr<std::unique_ptr<DurableRedis>> redis =
      DurableRedis::Start(dir + "/redis");
  if (!redis.ok()) return redis.status();
  out.redis = *std::move(redis);
  flags.push_back("--store=" + out.redis->url());
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, flags);
  if (!server.ok()) return server.status();
  out.server = *std::move(server);
  absl::StatusOr<std::unique_ptr<client::Client>> client =
      client::Client::Connect(out.server->ClientOptionsFor());
  if (!client.ok()) return client.status();
  absl::StatusOr<v1::Session> session = (*client)->CreateSession(RunningExampleRequest());
  if (!session.ok()) return session.status();
  out.session = session->id();
  return out;
}

// Redis stalled for `pause` on a thread of its own while `burst` runs; resumed
// whatever happens.
template <typename Burst>
auto WhileRedisStalls(DurableRedis& redis, std::chrono::milliseconds pause, Burst burst) {
  redis.Pause();
  std::thread resume([&] {
    std::this_thread::sleep_for(pause);
    redis.Resume();
  });
  auto result = burst();
  resume.join();
  return result;
}

// 64 robots created at once while Redis answers nothing for a second, on a server
// with 4 call threads: every call waits its turn and succeeds once Redis is back.
TEST(CallQueueTest, ABurstOfCallsWaitsForTheThreadsAStalledStoreHolds) {
  absl::StatusOr<StalledStore> setup =
      Start("call-burst", {"--max-call-threads=4", "--log-level=info"});
  ASSERT_TRUE(setup.ok()) << setup.status();
  auto stub = v1::Planner::NewStub(
      grpc::CreateChannel(setup->server->target(), grpc::InsecureChannelCredentials()));
  const std::vector<absl::Status> statuses =
      WhileRedisStalls(*setup->redis, std::chrono::milliseconds(1000), [&] {
        return CreateRobotsAtOnce(*stub, setup->session, 64, std::chrono::seconds(60));
      });
  int ok = 0;
  for (const absl::Status& s : statuses) ok += s.ok();
  EXPECT_EQ(ok, 64) << Tally(statuses);

  // Every robot is there, once.
  absl::StatusOr<std::unique_ptr<client::Client>> client =
      client::Client::Connect(setup->server->ClientOptionsFor());
  ASSERT_TRUE(client.ok()) << client.status();
  absl::StatusOr<std::vector<v1::Robot>> robots = (*client)->ListRobots(setup->session);
  ASSERT_TRUE(robots.ok()) << robots.status();
  EXPECT_EQ(robots->size(), 64u);
}

// Beyond the queue's bound a call is refused at once, with the limits, while the
// calls the threads and the queue hold are served once the store is back.
TEST(CallQueueTest, BeyondTheQueueACallIsRefusedWithItsLimits) {
  constexpr int kThreads = 2;
  constexpr int kQueued = 6;
  constexpr int kCalls = 40;
  absl::StatusOr<StalledStore> setup =
      Start("call-queue-full",
            {absl::StrCat("--max-call-threads=", kThreads),
             absl::StrCat("--max-queued-calls=", kQueued), "--log-level=info"});
  ASSERT_TRUE(setup.ok()) << setup.status();
  auto stub = v1::Planner::NewStub(
      grpc::CreateChannel(setup->server->target(), grpc::InsecureChannelCredentials()));
  const std::vector<absl::Status> statuses =
      WhileRedisStalls(*setup->redis, std::chrono::milliseconds(3000), [&] {
        return CreateRobotsAtOnce(*stub, setup->session, kCalls,
                                  std::chrono::seconds(60));
      });
  int ok = 0;
  int refused = 0;
  for (const absl::Status& s : statuses) {
    if (s.ok()) {
      ++ok;
      continue;
    }
    ASSERT_EQ(s.code(), C::kResourceExhausted) << Tally(statuses);
    ASSERT_EQ(rpc::ReasonOf(s), "TOO_MANY_CALLS") << Tally(statuses);
    EXPECT_EQ(rpc::MetadataOf(s, "max_call_threads"), absl::StrCat(kThreads)) << s;
    EXPECT_EQ(rpc::MetadataOf(s, "max_queued_calls"), absl::StrCat(kQueued)) << s;
    ++refused;
  }
  // The threads and the queue hold kThreads + kQueued of the calls that arrived
  // during the stall; a caller the scheduler started late may have come after it.
  EXPECT_GE(ok, kThreads + kQueued) << Tally(statuses);
  EXPECT_GT(refused, 0) << Tally(statuses);
  EXPECT_EQ(ok + refused, kCalls);
  if (::testing::Test::HasFailure()) {
    std::ifstream log(setup->server->log_file());
    std::cout << log.rdbuf();
  }
}

}  // namespace
}  // namespace opportune::testing::call_queue
