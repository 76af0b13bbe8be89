// Solves on a server that the system gives few threads (a container's pids limit,
// played with RLIMIT_NPROC): a solve asks for --solver-threads helpers, and when the
// system refuses one, std::thread throws. That ended the process (std::terminate from
// the helpers left joinable while the exception unwound). Now a solve runs on the
// threads it got, to the same plan, and every call is answered.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

// A namespace of its own: server_test is compiled as one unit.
namespace opportune::testing::thread_limit {
namespace {

TEST(ThreadLimitTest, SolvesUseTheThreadsTheSystemGives) {
  // From a limit where hardly a thread is left for solves up to one where some are.
  for (const int threads : {24, 28, 32, 40}) {
    SCOPED_TRACE(absl::StrCat(threads, " threads for the server's user"));
    const std::string dir = MakeTempDir(absl::StrCat("thread-limit-", threads));
    LaunchOptions launch;
    launch.max_user_threads = threads;
    absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(
        dir, {"--store=memory", "--solver-threads=64", "--plan-cache-mb=0"}, launch);
    ASSERT_TRUE(server.ok()) << server.status();
    absl::StatusOr<std::unique_ptr<client::Client>> client = (*server)->Connect();
    ASSERT_TRUE(client.ok()) << client.status();
    for (const std::string spec : {"po1.pref", "po2.pref", "po1.pref"}) {
      v1::CreateSessionRequest request = RunningExampleRequest(spec);
      request.mutable_options()->set_improvement_probabilities(true);
      request.mutable_options()->set_node_probabilities(true);
      absl::StatusOr<v1::Session> session = (*client)->CreateSession(request);
      ASSERT_TRUE(session.ok()) << spec << ": " << session.status() << "\n"
                                << "server log: " << (*server)->log_file();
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

}  // namespace
}  // namespace opportune::testing::thread_limit
