// Deadlines and cancellation reach inside a long solve, the model's parsing and
// building included: the server stops working on a session nobody waits for, and says
// so in its metrics and log, instead of finishing it.
#include <chrono>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/text_file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;

// A gridworld whose model alone takes seconds to build (about 7.6 M states), so that
// a deadline of a second passes while it is built, with a wide margin either way on a
// loaded machine (at 1.9 M states and 300 ms the call once ran out before the build).
v1::CreateSessionRequest LongSolve() {
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_model()->mutable_gridworld()->set_inline_(
      "size 600 600\nbattery 20\nregion a 1,1\nregion b 250,250\nregion e 0,0\n");
  return r;
}

// The server's log so far.
std::string LogOf(const ServerProcess& server) {
  std::string log;
  ReadTextFile(server.log_file(), log).IgnoreError();
  return log;
}

// Waits (bounded) until the metrics show `sample`.
bool MetricsShow(const ServerProcess& server, const std::string& sample) {
  for (int i = 0; i < 600; ++i) {
    absl::StatusOr<std::string> m = server.ScrapeMetrics();
    if (m.ok() && m->find(sample) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

TEST(LongSolveTest, DeadlineStopsTheSolveOnTheServer) {
  const std::string dir = MakeTempDir("deadline");
  auto server = ServerProcess::Start(dir, {"--store=memory"});
  ASSERT_TRUE(server.ok()) << server.status();
  client::ClientOptions o = (*server)->ClientOptionsFor();
  o.session_deadline = std::chrono::milliseconds(1000);
  auto client = client::Client::Connect(o).value();
  EXPECT_EQ(client->CreateSession(LongSolve()).status().code(),
            absl::StatusCode::kDeadlineExceeded);
  EXPECT_TRUE(MetricsShow(
      **server,
      "opportune_requests_total{method=\"CreateSession\",code=\"DEADLINE_EXCEEDED\"}"));
  // Stopped while the model was still being built (7.6 M states take seconds), not
  // only once the product's search began.
  EXPECT_THAT(LogOf(**server), HasSubstr("DEADLINE_EXCEEDED [] the call's deadline "
                                         "passed while solving (while building the "
                                         "model)"));
  EXPECT_EQ(client->GetServerStatus()->sessions(), 0u);
}

TEST(LongSolveTest, CancellationStopsTheSolveOnTheServer) {
  const std::string dir = MakeTempDir("cancel");
  auto server = ServerProcess::Start(dir, {"--store=memory"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = (*server)->Connect().value();
  grpc::ClientContext context;
  client->Prepare(context, "", std::chrono::milliseconds(120000));
  auto reader = client->stub().CreateSession(&context, LongSolve());
  v1::CreateSessionResponse first;
  ASSERT_TRUE(reader->Read(&first));  // the solve has started
  EXPECT_TRUE(first.has_progress());
  context.TryCancel();
  while (reader->Read(&first)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_TRUE(MetricsShow(
      **server, "opportune_requests_total{method=\"CreateSession\",code=\"CANCELLED\"}"));
  EXPECT_EQ(client->GetServerStatus()->sessions(), 0u);
}

}  // namespace
}  // namespace opportune::testing
