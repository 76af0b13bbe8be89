// Solves on a server that the system gives few threads (a container's pids limit,
// played with RLIMIT_NPROC): a solve asks for --solver-threads helpers, and when the
// system refuses one, std::thread throws. That ended the process (std::terminate from
// the helpers left joinable while the exception unwound). Now a solve runs on the
// threads it got, to the same plan, and every call is answered.
#include <signal.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

// A namespace of its own: server_test is compiled as one unit.
namespace opportune::testing::thread_limit {
namespace {

std::unique_ptr<ServerProcess> StartWithThreads(int threads) {
  const std::string dir = MakeTempDir(absl::StrCat("thread-limit-", threads));
  LaunchOptions launch;
  launch.max_user_threads = threads;
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(
      dir, {"--store=memory", "--solver-threads=64", "--plan-cache-mb=0"}, launch);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

v1::CreateSessionRequest ProbabilitiesRequest(const std::string& spec) {
  v1::CreateSessionRequest request = RunningExampleRequest(spec);
  request.mutable_options()->set_improvement_probabilities(true);
  request.mutable_options()->set_node_probabilities(true);
  return request;
}

TEST(ThreadLimitTest, SolvesUseTheThreadsTheSystemGives) {
  // From a limit where hardly a thread is left for solves to one where some are.
  for (const int threads : {24, 28, 32, 40}) {
    SCOPED_TRACE(absl::StrCat(threads, " threads for the server's user"));
    std::unique_ptr<ServerProcess> server = StartWithThreads(threads);
    ASSERT_NE(server, nullptr);
    absl::StatusOr<std::unique_ptr<client::Client>> client = server->Connect();
    ASSERT_TRUE(client.ok()) << client.status();
    for (const std::string spec : {"po1.pref", "po2.pref", "po1.pref"}) {
      absl::StatusOr<v1::Session> session =
          (*client)->CreateSession(ProbabilitiesRequest(spec));
      ASSERT_TRUE(session.ok()) << spec << ": " << session.status() << "\n"
                                << "server log: " << server->log_file();
      v1::GetActionRequest act;
      act.set_session_id(session->id());
      act.set_state("x=2,y=1,battery=4");
      absl::StatusOr<v1::ActionResponse> action = (*client)->GetAction(act);
      ASSERT_TRUE(action.ok()) << action.status();
      EXPECT_FALSE(action->decision().action().empty());
    }
    absl::StatusOr<v1::ServerStatus> status = (*client)->GetServerStatus();
    ASSERT_TRUE(status.ok()) << status.status();
    EXPECT_EQ(status->sessions(), 3u);
  }
}

// Fewer threads still: the server serves what it can with the threads it started, and
// what it cannot is refused (RESOURCE_EXHAUSTED), never a crash or a hang; SIGTERM
// stops it. Below what it needs to start, it refuses to start, saying why (gRPC
// itself aborts when it cannot start its threads).
TEST(ThreadLimitTest, WithAlmostNoThreadLeftCallsAreServedOrRefused) {
  for (const int threads : {12, 16}) {
    const std::string dir = MakeTempDir(absl::StrCat("thread-floor-", threads));
    LaunchOptions launch;
    launch.max_user_threads = threads;
    absl::StatusOr<std::unique_ptr<ServerProcess>> server =
        ServerProcess::Start(dir, {"--store=memory"}, launch);
    ASSERT_FALSE(server.ok()) << threads;
    EXPECT_THAT(std::string(server.status().message()),
                ::testing::HasSubstr("below the 20 threads the server needs to start"))
        << threads;
  }
  for (const int threads : {20, 22}) {
    SCOPED_TRACE(absl::StrCat(threads, " threads for the server's user"));
    std::unique_ptr<ServerProcess> server = StartWithThreads(threads);
    ASSERT_NE(server, nullptr);
    absl::StatusOr<std::unique_ptr<client::Client>> client = server->Connect();
    ASSERT_TRUE(client.ok()) << client.status();
    for (const std::string spec : {"po1.pref", "po2.pref"}) {
      absl::StatusOr<v1::Session> session =
          (*client)->CreateSession(ProbabilitiesRequest(spec));
      if (!session.ok()) {
        EXPECT_EQ(session.status().code(), absl::StatusCode::kResourceExhausted)
            << session.status();
        continue;
      }
      v1::GetActionRequest act;
      act.set_session_id(session->id());
      act.set_state("x=2,y=1,battery=4");
      absl::StatusOr<v1::ActionResponse> action = (*client)->GetAction(act);
      EXPECT_TRUE(action.ok()) << action.status();
    }
    absl::StatusOr<v1::ServerStatus> status = (*client)->GetServerStatus();
    EXPECT_TRUE(status.ok()) << status.status();
    server->Signal(SIGTERM);
    absl::StatusOr<int> exit = server->Wait();
    ASSERT_TRUE(exit.ok()) << exit.status();
    EXPECT_EQ(*exit, 0);
  }
}

}  // namespace
}  // namespace opportune::testing::thread_limit
