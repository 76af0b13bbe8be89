// Hostile requests against the real server: oversized, deeply nested, invalid UTF-8,
// out-of-range numbers, undecodable bytes, replay conflicts, work past its deadline,
// and calls during a drain. Each asserts the gRPC code, the ErrorInfo reason, and a
// message that a default client can read (valid UTF-8, at most 1 KiB: a longer one
// used to exceed gRPC's 8 KiB metadata limit and reach the client as RESOURCE_EXHAUSTED
// "received initial metadata size exceeds limit"). Meanwhile a canary on a connection
// of its own keeps being answered, each call within a 3 s deadline.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/generic/generic_stub.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "tests/server/server_process.h"
#include "tests/server/suite_server.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

std::shared_ptr<grpc::Channel> OwnConnection(const std::string& target) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // not shared with other channels
  return grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
}

void Deadline(grpc::ClientContext& context, std::chrono::milliseconds ms) {
  context.set_deadline(std::chrono::system_clock::now() + ms);
}

// The health status of `service` ("SERVING", ...), or "error CODE".
std::string Health(const std::shared_ptr<grpc::Channel>& channel,
                   const std::string& service) {
  auto health = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  Deadline(context, std::chrono::milliseconds(3000));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status s = health->Check(&context, request, &response);
  return s.ok() ? grpc::health::v1::HealthCheckResponse::ServingStatus_Name(
                      response.status())
                : absl::StrCat("error ", s.error_code());
}

// The error as a default client sees it, checked for readability.
void ExpectReadable(const absl::Status& s, absl::StatusCode code,
                    absl::string_view reason) {
  EXPECT_EQ(s.code(), code) << s;
  EXPECT_EQ(rpc::ReasonOf(s), reason) << s;
  EXPECT_LE(s.message().size(), kMaxMessageBytes);
  EXPECT_EQ(EscapeToUtf8(s.message()), s.message()) << "not valid UTF-8: " << s;
  EXPECT_THAT(std::string(s.message()), ::testing::Not(HasSubstr("metadata size")));
}

// Calls the server on its own connection every 50 ms while a test runs, and at least
// once however short the test (a busy machine may start the thread late); every call
// must succeed within 3 s.
class Canary {
 public:
  Canary(const std::string& target, std::string session)
      : stub_(v1::Planner::NewStub(OwnConnection(target))), session_(std::move(session)) {
    thread_ = std::thread([this] {
      do {
        grpc::ClientContext context;
        Deadline(context, std::chrono::milliseconds(3000));
        v1::GetActionRequest request;
        request.set_session_id(session_);
        request.set_state("x=2,y=1,battery=4");
        v1::ActionResponse response;
        const grpc::Status s = stub_->GetAction(&context, request, &response);
        ++calls_;
        if (!s.ok()) {
          ++failures_;
          last_error_ = s.error_message();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      } while (!stop_);
    });
  }
  ~Canary() { Stop(); }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  int calls() const { return calls_; }
  int failures() const { return failures_; }
  std::string last_error() const { return last_error_; }

 private:
  std::unique_ptr<v1::Planner::Stub> stub_;
  std::string session_;
  std::atomic<bool> stop_{false};
  std::atomic<int> calls_{0};
  std::atomic<int> failures_{0};
  std::string last_error_;
  std::thread thread_;
};

class HostileRequestTest : public SuiteServerTest<HostileRequestTest> {
 protected:
  static void SetUpTestSuite() {
    MakeSuiteDir("hostile");
    ASSERT_NO_FATAL_FAILURE(StartServer({"--store=memory", "--max-model-memory-mb=64"}));
    auto c = server().Connect();
    ASSERT_TRUE(c.ok());
    client_ = c->release();
    absl::StatusOr<v1::Session> s = client_->CreateSession(RunningExampleRequest());
    ASSERT_TRUE(s.ok()) << s.status();
    session_ = new std::string(s->id());
  }
  static void TearDownTestSuite() {
    delete client_;
    client_ = nullptr;
    delete session_;
    session_ = nullptr;
    SuiteServerTest::TearDownTestSuite();
  }
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(SuiteServerTest::SetUp());
    ASSERT_NE(session_, nullptr) << "the suite's session was not created";
    canary_ = std::make_unique<Canary>(server().target(), *session_);
  }
  void TearDown() override {
    if (canary_ == nullptr) return;  // SetUp failed
    canary_->Stop();
    EXPECT_GT(canary_->calls(), 0);
    EXPECT_EQ(canary_->failures(), 0) << canary_->last_error();
  }

  static absl::Status Create(
      const v1::CreateSessionRequest& r,
      std::chrono::milliseconds deadline = std::chrono::seconds(60)) {
    grpc::ClientContext context;
    Deadline(context, deadline);
    auto reader = client_->stub().CreateSession(&context, r);
    v1::CreateSessionResponse m;
    while (reader->Read(&m)) {
    }
    return rpc::FromGrpcStatus(reader->Finish());
  }
  static v1::CreateSessionRequest WithSpec(const std::string& text) {
    v1::CreateSessionRequest r = RunningExampleRequest();
    r.mutable_specification()->set_text(text);
    return r;
  }
  static v1::CreateSessionRequest WithModel(const std::string& format,
                                            const std::string& text) {
    v1::CreateSessionRequest r = RunningExampleRequest();
    if (format == "json") r.mutable_model()->mutable_json()->set_inline_(text);
    if (format == "grid") r.mutable_model()->mutable_gridworld()->set_inline_(text);
    if (format == "prism") {
      r.mutable_model()->mutable_prism()->mutable_tra()->set_inline_(text);
      r.mutable_model()->mutable_prism()->mutable_lab()->set_inline_(
          "0=\"init\"\n0: 0\n");
    }
    return r;
  }
  // A unary call with raw request bytes, as a broken or hostile client sends them.
  static absl::Status RawUnary(const std::string& method, const std::string& bytes) {
    grpc::GenericStub stub(client_->channel());
    grpc::ClientContext context;
    Deadline(context, std::chrono::milliseconds(10000));
    grpc::Slice slice(bytes);
    grpc::ByteBuffer request(&slice, 1);
    grpc::ByteBuffer response;
    std::mutex mu;
    std::condition_variable cv;
    bool done = false;
    grpc::Status status;
    stub.UnaryCall(&context, method, grpc::StubOptions(), &request, &response,
                   [&](grpc::Status s) {
                     std::lock_guard<std::mutex> lock(mu);
                     status = std::move(s);
                     done = true;
                     cv.notify_all();
                   });
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done; });
    return rpc::FromGrpcStatus(status);
  }

  // Sends `bytes` as the one message of a bidirectional stream `method`, half-closes,
  // and reads until the stream ends: the messages read and the status.
  static std::pair<int, absl::Status> RawStream(const std::string& method,
                                                const std::string& bytes) {
    grpc::GenericStub stub(client_->channel());
    grpc::ClientContext context;
    Deadline(context, std::chrono::milliseconds(10000));
    grpc::CompletionQueue cq;
    auto next = [&cq] {
      void* tag = nullptr;
      bool ok = false;
      cq.Next(&tag, &ok);
      return ok;
    };
    std::unique_ptr<grpc::GenericClientAsyncReaderWriter> call =
        stub.PrepareCall(&context, method, &cq);
    call->StartCall(nullptr);
    next();
    grpc::Slice slice(bytes);
    grpc::ByteBuffer message(&slice, 1);
    call->Write(message, nullptr);
    next();
    call->WritesDone(nullptr);
    next();
    int read = 0;
    for (;;) {
      grpc::ByteBuffer answer;
      call->Read(&answer, nullptr);
      if (!next()) break;
      ++read;
    }
    grpc::Status status;
    call->Finish(&status, nullptr);
    next();
    cq.Shutdown();
    while (next()) {
    }
    return {read, rpc::FromGrpcStatus(status)};
  }

  static client::Client* client_;
  static std::string* session_;
  std::unique_ptr<Canary> canary_;
};

client::Client* HostileRequestTest::client_ = nullptr;
std::string* HostileRequestTest::session_ = nullptr;

using C = absl::StatusCode;

TEST_F(HostileRequestTest, HugeSpecificationsAreQuotedAsBoundedExcerpts) {
  // 12 MB on one line with the fault at its end.
  std::string conjunction = "outcome A = ";
  for (int i = 0; i < 3000000; ++i) conjunction += "a & ";
  ExpectReadable(Create(WithSpec(conjunction)), C::kInvalidArgument, "BAD_SPECIFICATION");
  ExpectReadable(Create(WithSpec("outcome A = " + std::string(10000, '(') + "a" +
                                 std::string(10000, ')'))),
                 C::kInvalidArgument, "BAD_SPECIFICATION");
  ExpectReadable(Create(WithSpec("outcome A = " + std::string(200000, '!') + "a")),
                 C::kInvalidArgument, "BAD_SPECIFICATION");
  ExpectReadable(Create(WithSpec("outcome " + std::string(1 << 20, 'N') + " = F a\n")),
                 C::kInvalidArgument, "BAD_SPECIFICATION");
  // The same through ValidateSpecification: an answer, with the error in it.
  v1::Specification spec;
  spec.set_text(conjunction);
  absl::StatusOr<v1::ValidateSpecificationResponse> v =
      client_->ValidateSpecification(spec);
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_FALSE(v->valid());
  EXPECT_LE(v->error().size(), kMaxMessageBytes);
  EXPECT_THAT(v->error(), HasSubstr("specification:1:12000012: error:"));
}

TEST_F(HostileRequestTest, HugeIdentifiersAndStatesGiveBoundedErrors) {
  v1::GetSessionRequest get;
  get.set_session_id(std::string(4 << 20, 's'));
  grpc::ClientContext context;  // no x-opportune-session header: the id is in the body
  Deadline(context, std::chrono::milliseconds(10000));
  v1::Session out;
  ExpectReadable(rpc::FromGrpcStatus(client_->stub().GetSession(&context, get, &out)),
                 C::kNotFound, "SESSION_NOT_FOUND");
  // Through the client, which leaves such an id out of its routing header.
  ExpectReadable(client_->GetSession(std::string(4 << 20, 's')).status(), C::kNotFound,
                 "SESSION_NOT_FOUND");
  ExpectReadable(client_->GetSession("\xff\xfe").status(), C::kInvalidArgument,
                 "BAD_REQUEST");
  v1::GetActionRequest act;
  act.set_session_id(*session_);
  act.set_state(std::string(1 << 20, '7'));
  ExpectReadable(client_->GetAction(act).status(), C::kInvalidArgument, "BAD_STATE");
  act.set_state("x=" + std::string(1 << 20, 'x') + ",y=1");
  ExpectReadable(client_->GetAction(act).status(), C::kInvalidArgument, "BAD_STATE");
}

TEST_F(HostileRequestTest, InvalidUtf8AndOutOfRangeNumbersInModels) {
  for (const std::string& json :
       {std::string("\xff\xfe{{{"), std::string("\xc3\xa9"),
        std::string(R"({"propositions": ["a"], "initial": [0], "states": [{"labels": [],
           "choices": [{"action": "go", "transitions": [[0, 1e400]]}]}]})"),
        std::string(R"({"propositions": ["\xc3\xa9"], "initial": [0], "states": [)") +
            std::string(100000, '[')}) {
    ExpectReadable(Create(WithModel("json", json)), C::kInvalidArgument, "BAD_MODEL");
  }
  ExpectReadable(Create(WithModel("grid", "size 5 5\nregion f 4,2147483647\n")),
                 C::kInvalidArgument, "BAD_MODEL");
  ExpectReadable(Create(WithModel("grid", "size 5 5\nstochastic 1,1 stay nan N 1\n")),
                 C::kInvalidArgument, "BAD_MODEL");
  ExpectReadable(Create(WithModel("grid", "size 5 5\nregion \xff\xfe 1,1\n")),
                 C::kInvalidArgument, "BAD_MODEL");
  // Within the state limit, over the server's model memory budget (64 MiB here).
  ExpectReadable(Create(WithModel("grid", "size 4096 4096\n")), C::kResourceExhausted,
                 "MODEL_TOO_LARGE");
  ExpectReadable(Create(WithModel("prism", "2147483648 1 1\n")), C::kInvalidArgument,
                 "BAD_MODEL");
  ExpectReadable(Create(WithModel("prism", "100000000 100000000 100000000\n")),
                 C::kResourceExhausted, "MODEL_TOO_LARGE");
}

TEST_F(HostileRequestTest, SpecificationsThatDoNotFitTheModelOrTheLimits) {
  ExpectReadable(Create(WithSpec("outcome A = F zzz\n")), C::kInvalidArgument,
                 "UNKNOWN_PROPOSITION");
  std::string many = "outcome A = F p0";
  for (int i = 1; i < 65; ++i) absl::StrAppend(&many, " | F p", i);
  ExpectReadable(Create(WithSpec(many)), C::kResourceExhausted,
                 "SPECIFICATION_TOO_LARGE");
}

TEST_F(HostileRequestTest, UndecodableRequestBytesAreInvalidArgument) {
  ExpectReadable(RawUnary("/opportune.v1.Planner/GetSession", "\xff\xff\xff\xff garbage"),
                 C::kInvalidArgument, "BAD_REQUEST");
  // Field 1 (session_id, a string) holding invalid UTF-8.
  ExpectReadable(
      RawUnary("/opportune.v1.Planner/GetSession", std::string("\x0a\x02\xff\xfe")),
      C::kInvalidArgument, "BAD_REQUEST");
  // A well-formed request still works on the same channel.
  EXPECT_TRUE(client_->GetSession(*session_).ok());
}

// On an action stream gRPC answers nothing for a message it cannot decode: the read
// fails as if the client had half-closed, and the stream ends with what the server
// answered before (nothing here) and its own status.
TEST_F(HostileRequestTest, AnUndecodableStreamMessageEndsTheStream) {
  for (const char* method : {"/opportune.v1.Planner/StreamActions",
                             "/opportune.v1.Planner/StreamActionBatches"}) {
    const auto [read, status] = RawStream(method, "\xff\xff\xff\xff garbage");
    EXPECT_EQ(read, 0) << method;
    EXPECT_TRUE(status.ok()) << method << ": " << status;
  }
  EXPECT_TRUE(client_->GetSession(*session_).ok());
}

TEST_F(HostileRequestTest, AReplayWithAnotherPayloadIsAConflict) {
  v1::CreateRobotRequest create;
  create.set_session_id(*session_);
  create.set_robot_id("replayer");
  create.set_state("x=2,y=1,battery=4");
  ASSERT_TRUE(client_->CreateRobot(create).ok());
  v1::GetActionRequest update;
  update.set_session_id(*session_);
  update.set_robot_id("replayer");
  update.set_seq(1);
  update.set_state("x=1,y=1,battery=3");
  absl::StatusOr<v1::ActionResponse> first = client_->GetAction(update);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->replayed());
  // The identical update again: the stored answer.
  absl::StatusOr<v1::ActionResponse> again = client_->GetAction(update);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->replayed());
  EXPECT_EQ(again->decision().SerializeAsString(), first->decision().SerializeAsString());
  // The same seq with another state, action or resync flag: an error, nothing applied.
  for (int change = 0; change < 3; ++change) {
    v1::GetActionRequest other = update;
    if (change == 0) other.set_state("x=0,y=1,battery=3");
    if (change == 1) other.set_action("west");
    if (change == 2) other.set_resync(true);
    absl::Status s = client_->GetAction(other).status();
    ExpectReadable(s, C::kFailedPrecondition, "SEQUENCE_REUSED");
    EXPECT_EQ(rpc::MetadataOf(s, "expected_seq"), "2");
  }
  absl::StatusOr<v1::Robot> robot = client_->GetRobot(*session_, "replayer");
  ASSERT_TRUE(robot.ok());
  EXPECT_EQ(robot->seq(), 1u);
  EXPECT_EQ(robot->decision().state(), "(x=1,y=1,battery=3)");
}

TEST_F(HostileRequestTest, TranslationStopsAtTheDeadline) {
  // 2^24 automaton states: minutes of work, bounded by the call's 2 s deadline.
  std::string big = "outcome A = F p0";
  for (int i = 1; i < 24; ++i) absl::StrAppend(&big, " & F p", i);
  const auto begin = Clock::now();
  absl::Status s = Create(WithSpec(big), std::chrono::milliseconds(2000));
  EXPECT_EQ(s.code(), C::kDeadlineExceeded) << s;
  v1::Specification spec;
  spec.set_text(big);
  grpc::ClientContext context;
  Deadline(context, std::chrono::milliseconds(2000));
  v1::ValidateSpecificationRequest request;
  *request.mutable_specification() = spec;
  v1::ValidateSpecificationResponse response;
  EXPECT_EQ(
      client_->stub().ValidateSpecification(&context, request, &response).error_code(),
      grpc::StatusCode::DEADLINE_EXCEEDED);
  // The server stopped working on them: a drain-free status call answers at once, and
  // the work did not go on for minutes (both calls together well under a minute).
  EXPECT_TRUE(client_->GetServerStatus().ok());
  EXPECT_LT(Clock::now() - begin, std::chrono::seconds(60));
}

TEST(WorkLimitTest, MaxSolveSecondsBoundsWorkWhateverTheDeadline) {
  auto server = ServerProcess::Start(MakeTempDir("work-limit"),
                                     {"--store=memory", "--max-solve-seconds=1"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  std::string big = "outcome A = F p0";
  for (int i = 1; i < 24; ++i) absl::StrAppend(&big, " & F p", i);
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_specification()->set_text(big);
  grpc::ClientContext context;
  Deadline(context, std::chrono::milliseconds(120000));  // the client would wait
  auto reader = (*c)->stub().CreateSession(&context, r);
  v1::CreateSessionResponse m;
  while (reader->Read(&m)) {
  }
  ExpectReadable(rpc::FromGrpcStatus(reader->Finish()), C::kDeadlineExceeded,
                 "SOLVE_TOO_LONG");
  // A validation stopped by the limit is the call's error, not an invalid verdict.
  grpc::ClientContext validate_context;
  Deadline(validate_context, std::chrono::milliseconds(120000));
  v1::ValidateSpecificationRequest validate;
  validate.mutable_specification()->set_text(big);
  v1::ValidateSpecificationResponse verdict;
  ExpectReadable(rpc::FromGrpcStatus((*c)->stub().ValidateSpecification(
                     &validate_context, validate, &verdict)),
                 C::kDeadlineExceeded, "SOLVE_TOO_LONG");
  // Ordinary work is unaffected.
  EXPECT_TRUE((*c)->CreateSession(RunningExampleRequest()).ok());
}

TEST(HealthTest, ThePlannerServiceReportsItsStatusByName) {
  auto server = ServerProcess::Start(MakeTempDir("health"), {"--store=memory"});
  ASSERT_TRUE(server.ok()) << server.status();
  const auto channel = OwnConnection((*server)->target());
  auto check = [&](const std::string& service) { return Health(channel, service); };
  EXPECT_EQ(check(""), "SERVING");
  EXPECT_EQ(check("opportune.v1.Planner"), "SERVING");
  EXPECT_EQ(check("no.such.Service"),
            absl::StrCat("error ", grpc::StatusCode::NOT_FOUND));
}

TEST(DrainTest, NewCallsDuringTheWindowSeeDrainingAndTheServerExitsWithinIt) {
  auto server = ServerProcess::Start(
      MakeTempDir("drain-window"),
      {"--store=memory", "--drain-seconds=4", "--drain-linger-seconds=4"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  absl::StatusOr<v1::Session> session = (*c)->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  // An open stream that never sends: it must not keep the server beyond the window.
  std::unique_ptr<client::ActionStream> idle = (*c)->OpenActionStream(session->id());
  auto check = [&](const std::string& service) {
    return Health((*c)->channel(), service);
  };
  ASSERT_EQ(check("opportune.v1.Planner"), "SERVING");

  const auto begin = Clock::now();
  (*server)->Signal(SIGTERM);
  // The drain starts at once; a loaded machine may take a moment to run its thread.
  for (int i = 0; i < 60 && check("") != "NOT_SERVING"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // Within the window: probes see NOT_SERVING, new calls DRAINING, on the open
  // channel and on a new connection alike.
  EXPECT_EQ(check(""), "NOT_SERVING");
  EXPECT_EQ(check("opportune.v1.Planner"), "NOT_SERVING");
  ExpectReadable((*c)->GetServerStatus().status(), C::kUnavailable, "DRAINING");
  client::ClientOptions fresh = (*server)->ClientOptionsFor();
  auto other = client::Client::Connect(fresh);
  ASSERT_TRUE(other.ok());
  ExpectReadable((*other)->GetSession(session->id()).status(), C::kUnavailable,
                 "DRAINING");
  // The server exits by the end of the window (plus the second it gives cancelled
  // calls), whatever is in flight.
  absl::StatusOr<int> exit = (*server)->Wait(10000);
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, 0);
  EXPECT_LT(Clock::now() - begin, std::chrono::seconds(9));  // 4 s window, 1 s grace
  idle->Cancel();
}

}  // namespace
}  // namespace opportune::testing
