// The action streams' resources against the real server: open streams hold no thread
// (a server limited to 256 threads serves hundreds of idle streams and every other
// client), the stream limits refuse with TOO_MANY_STREAMS, idle streams are ended
// with STREAM_IDLE, and a drain ends idle streams at once with DRAINING.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "tests/server/server_process.h"

// A namespace of its own: server_test is compiled as one unit.
namespace opportune::testing::stream_resources {
namespace {

using C = absl::StatusCode;

// A connection of its own (not shared with the other channels of the test).
std::shared_ptr<grpc::Channel> OwnConnection(const std::string& target) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
}

// A StreamActions call of a tenant (by token), with a deadline that bounds the test.
class Stream {
 public:
  Stream(v1::Planner::Stub& stub, const std::string& token,
         std::chrono::seconds deadline = std::chrono::seconds(120)) {
    if (!token.empty()) context_.AddMetadata("authorization", "Bearer " + token);
    context_.set_deadline(std::chrono::system_clock::now() + deadline);
    rw_ = stub.StreamActions(&context_);
  }

  // Sends an update that names no robot and reads the server's answer to it (an error
  // of that update, ROBOT_NOT_FOUND; the stream goes on): true when it came.
  bool Ping() {
    v1::RobotUpdate update;
    update.set_session_id("no-such-session");
    update.set_seq(1);
    if (!rw_->Write(update)) return false;
    v1::StreamActionsResponse answer;
    if (!rw_->Read(&answer) || !answer.has_error()) return false;
    return rpc::ReasonOf(rpc::FromRpcStatus(answer.error())) == "ROBOT_NOT_FOUND";
  }

  // Waits for the server to end the stream (without half-closing it) and gives its
  // status.
  absl::Status AwaitEnd() {
    v1::StreamActionsResponse ignored;
    while (rw_->Read(&ignored)) {
    }
    return rpc::FromGrpcStatus(rw_->Finish());
  }

  // Half-closes and gives the final status.
  absl::Status Close() {
    rw_->WritesDone();
    return AwaitEnd();
  }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::RobotUpdate, v1::StreamActionsResponse>>
      rw_;
};

void ExpectTooManyStreams(const absl::Status& s, const std::string& scope) {
  EXPECT_EQ(s.code(), C::kResourceExhausted) << s;
  EXPECT_EQ(rpc::ReasonOf(s), "TOO_MANY_STREAMS") << s;
  EXPECT_EQ(rpc::MetadataOf(s, "scope"), scope) << s;
}

std::string WriteTokens(const std::string& dir) {
  const std::string path = dir + "/tokens";
  std::ofstream(path) << "fleet-token fleet\nops-token ops\n";
  return path;
}

grpc::Status GetServerStatus(v1::Planner::Stub& stub, const std::string& token,
                             v1::ServerStatus& status) {
  grpc::ClientContext context;
  context.AddMetadata("authorization", "Bearer " + token);
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  return stub.GetServerStatus(&context, v1::GetServerStatusRequest(), &status);
}

// The operator's report: a server that may have 256 threads (a container's pids
// limit), one client holding hundreds of idle streams. Before the streams used the
// callback API each held a thread, and once the threads ran out every call of every
// client failed with RESOURCE_EXHAUSTED "Server Threadpool Exhausted". The limits
// come from the environment, which older servers ignore.
TEST(StreamResourcesTest, IdleStreamsHoldNoThreadAndTheLimitRefusesMore) {
  constexpr int kStreams = 320;
  const std::string dir = MakeTempDir("thread-limit");
  LaunchOptions launch;
  launch.max_user_threads = 256;
  launch.env = {absl::StrCat("OPPORTUNE_MAX_STREAMS=", kStreams),
                "OPPORTUNE_STREAM_IDLE_SECONDS=0"};
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(
      dir, {"--store=memory", "--tokens=" + WriteTokens(dir)}, launch);
  ASSERT_TRUE(server.ok()) << server.status();

  // One client (one connection) opens the streams; each is answered.
  auto fleet = v1::Planner::NewStub(OwnConnection((*server)->target()));
  std::vector<std::unique_ptr<Stream>> streams;
  int answered = 0;
  for (int i = 0; i < kStreams; ++i) {
    streams.push_back(std::make_unique<Stream>(*fleet, "fleet-token"));
    if (streams.back()->Ping()) ++answered;
  }
  EXPECT_EQ(answered, kStreams);

  // Another client, on its own connection, is served as usual.
  auto ops_client =
      client::Client::Connect((*server)->ClientOptionsFor("ops-token")).value();
  v1::ServerStatus status;
  auto ops = v1::Planner::NewStub(OwnConnection((*server)->target()));
  const grpc::Status got = GetServerStatus(*ops, "ops-token", status);
  ASSERT_TRUE(got.ok()) << got.error_code() << " " << got.error_message();
  EXPECT_EQ(status.open_streams(), uint64_t(answered));
  absl::StatusOr<v1::Session> session =
      ops_client->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  for (int i = 0; i < 20; ++i) {
    v1::GetActionRequest request;
    request.set_session_id(session->id());
    request.set_state("x=2,y=1,battery=4");
    absl::StatusOr<v1::ActionResponse> action = ops_client->GetAction(request);
    ASSERT_TRUE(action.ok()) << action.status();
  }

  // A stream beyond the limit is refused at once, whoever opens it.
  ExpectTooManyStreams(Stream(*fleet, "fleet-token").AwaitEnd(), "server");
  ExpectTooManyStreams(Stream(*ops, "ops-token").AwaitEnd(), "server");

  // Closed streams make room again.
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(streams[size_t(i)]->Close().ok());
  bool reopened = false;
  for (int attempt = 0; attempt < 100 && !reopened; ++attempt) {
    Stream again(*ops, "ops-token");
    reopened = again.Ping();
    if (!reopened) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(reopened);
  for (size_t i = 10; i < streams.size(); ++i) streams[i]->Close().IgnoreError();
}

TEST(StreamResourcesTest, ATenantOverItsLimitIsRefusedWhileAnotherOpensStreams) {
  const std::string dir = MakeTempDir("tenant-limit");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--tokens=" + WriteTokens(dir),
                                 "--max-streams=100", "--max-streams-per-tenant=3"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(OwnConnection((*server)->target()));
  std::vector<std::unique_ptr<Stream>> fleet;
  for (int i = 0; i < 3; ++i) {
    fleet.push_back(std::make_unique<Stream>(*stub, "fleet-token"));
    EXPECT_TRUE(fleet.back()->Ping());
  }
  ExpectTooManyStreams(Stream(*stub, "fleet-token").AwaitEnd(), "tenant");
  // The other tenant has streams of its own.
  std::vector<std::unique_ptr<Stream>> ops;
  for (int i = 0; i < 3; ++i) {
    ops.push_back(std::make_unique<Stream>(*stub, "ops-token"));
    EXPECT_TRUE(ops.back()->Ping());
  }
  ExpectTooManyStreams(Stream(*stub, "ops-token").AwaitEnd(), "tenant");
  // A stream the first tenant closes is its to open again.
  EXPECT_TRUE(fleet.back()->Close().ok());
  fleet.pop_back();
  bool reopened = false;
  for (int attempt = 0; attempt < 100 && !reopened; ++attempt) {
    auto again = std::make_unique<Stream>(*stub, "fleet-token");
    reopened = again->Ping();
    if (reopened) {
      fleet.push_back(std::move(again));
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  EXPECT_TRUE(reopened);
  for (auto& s : fleet) EXPECT_TRUE(s->Close().ok());
  for (auto& s : ops) EXPECT_TRUE(s->Close().ok());
}

TEST(StreamResourcesTest, AnIdleStreamIsEndedAndABusyOneIsNot) {
  const std::string dir = MakeTempDir("idle");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--stream-idle-seconds=2"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(OwnConnection((*server)->target()));
  Stream idle(*stub, "");
  ASSERT_TRUE(idle.Ping());
  // A stream that keeps sending, ten times as often as the idle time, stays open
  // while the idle one is ended.
  Stream busy(*stub, "");
  ASSERT_TRUE(busy.Ping());
  std::atomic<bool> idle_ended{false};
  std::atomic<int> answered{0};
  std::thread sender([&] {
    for (int i = 0; i < 300 && !idle_ended; ++i) {  // 60 s at most
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      if (!busy.Ping()) return;
      ++answered;
    }
  });
  const absl::Status end = idle.AwaitEnd();  // bounded by the stream's deadline
  idle_ended = true;
  sender.join();
  EXPECT_EQ(end.code(), C::kUnavailable) << end;
  EXPECT_EQ(rpc::ReasonOf(end), "STREAM_IDLE") << end;
  EXPECT_EQ(rpc::MetadataOf(end, "idle_seconds"), "2") << end;
  EXPECT_GT(answered.load(), 0);
  // The busy stream is still served.
  EXPECT_TRUE(busy.Ping());
  EXPECT_TRUE(busy.Close().ok());
  // The idle stream's end is counted like any stream's.
  absl::StatusOr<std::string> metrics = (*server)->ScrapeMetrics();
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(
      metrics->find(
          R"(opportune_requests_total{method="StreamActions",code="UNAVAILABLE"} 1)"),
      std::string::npos)
      << *metrics;
}

// Before, the drain ended a stream only at its next update or, for an idle one, when
// the window closed and the server cancelled it: a fleet of idle robots kept a
// draining replica for the whole window.
TEST(StreamResourcesTest, TheDrainEndsIdleStreamsAtOnce) {
  constexpr int kStreams = 20;
  const std::string dir = MakeTempDir("drain-streams");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--drain-seconds=120"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(OwnConnection((*server)->target()));
  std::vector<std::unique_ptr<Stream>> streams;
  for (int i = 0; i < kStreams; ++i) {
    streams.push_back(std::make_unique<Stream>(*stub, ""));
    ASSERT_TRUE(streams.back()->Ping());
  }
  Stream silent(*stub, "");  // never sends anything
  (*server)->Signal(SIGTERM);
  for (auto& s : streams) {
    const absl::Status end = s->AwaitEnd();
    EXPECT_EQ(end.code(), C::kUnavailable) << end;
    EXPECT_EQ(rpc::ReasonOf(end), "DRAINING") << end;
  }
  const absl::Status end = silent.AwaitEnd();
  EXPECT_EQ(end.code(), C::kUnavailable) << end;
  EXPECT_EQ(rpc::ReasonOf(end), "DRAINING") << end;
  // With no call left the server stops long before its 120 s window.
  absl::StatusOr<int> exit = (*server)->Wait(60000);
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, 0);
}

}  // namespace
}  // namespace opportune::testing::stream_resources
