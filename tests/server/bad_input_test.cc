// The bad-input catalogue: malformed requests of every kind against the real server,
// each with the gRPC code, the ErrorInfo reason, the field violation and a piece of
// the message asserted; afterwards the server is still healthy and still answers.
#include <chrono>
#include <fstream>
#include <functional>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;

constexpr char kToken[] = "catalogue-token";

struct Context {
  client::Client* client;
  client::Client* anonymous;  // no token
  ServerProcess* server;
  std::string session;       // solved from everywhere, robot "r" at seq 1
  std::string initial_only;  // planned from the initial state only
};

struct Case {
  std::string name;
  std::function<absl::Status(Context&)> call;
  absl::StatusCode code;
  std::string reason;   // "" = none expected
  std::string field;    // "" = not checked
  std::string message;  // a substring of the message
};

v1::CreateSessionRequest WithSpec(const std::string& text) {
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_specification()->set_text(text);
  r.mutable_specification()->set_name("bad.pref");
  return r;
}

v1::CreateSessionRequest WithGrid(const std::string& text) {
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_model()->mutable_gridworld()->set_inline_(text);
  return r;
}

v1::CreateSessionRequest WithJson(const std::string& text) {
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_model()->mutable_json()->set_inline_(text);
  return r;
}

v1::CreateSessionRequest WithPrism(const std::string& tra, const std::string& lab) {
  v1::CreateSessionRequest r = RunningExampleRequest();
  r.mutable_model()->mutable_prism()->mutable_tra()->set_inline_(tra);
  if (!lab.empty()) r.mutable_model()->mutable_prism()->mutable_lab()->set_inline_(lab);
  r.mutable_specification()->set_text("outcome A = F goal\n");
  return r;
}

absl::Status Create(Context& c, const v1::CreateSessionRequest& r) {
  return c.client->CreateSession(r).status();
}

absl::Status Act(Context& c, uint64_t seq, const std::string& state,
                 const std::string& action = "", const std::string& robot = "r") {
  v1::GetActionRequest r;
  r.set_session_id(c.session);
  r.set_robot_id(robot);
  r.set_seq(seq);
  r.set_state(state);
  r.set_action(action);
  return c.client->GetAction(r).status();
}

absl::Status AddRobot(Context& c, const std::string& session, const std::string& id,
                      const std::string& state) {
  v1::CreateRobotRequest r;
  r.set_session_id(session);
  r.set_robot_id(id);
  r.set_state(state);
  return c.client->CreateRobot(r).status();
}

// An upload with a chosen header and chunks, as a careless client might send it.
absl::Status RawUpload(Context& c, bool header_first, const std::string& sha,
                       uint64_t size, const std::vector<std::string>& chunks) {
  grpc::ClientContext context;
  c.client->Prepare(context, "", std::chrono::milliseconds(10000));
  v1::Blob blob;
  auto writer = c.client->stub().UploadBlob(&context, &blob);
  v1::UploadBlobRequest m;
  if (header_first) {
    m.mutable_header()->set_sha256(sha);
    m.mutable_header()->set_size(size);
    writer->Write(m);
  }
  for (const std::string& chunk : chunks) {
    m.Clear();
    m.set_chunk(chunk);
    if (!writer->Write(m)) break;
  }
  writer->WritesDone();
  return rpc::FromGrpcStatus(writer->Finish());
}

absl::Status WithAuthorization(Context& c, const std::string& value) {
  grpc::ClientContext context;
  context.AddMetadata("authorization", value);
  v1::ServerStatus status;
  return rpc::FromGrpcStatus(c.anonymous->stub().GetServerStatus(
      &context, v1::GetServerStatusRequest(), &status));
}

std::vector<Case> Catalogue() {
  using C = absl::StatusCode;
  const std::string po1 = ReadExample("po1.pref");
  const std::string grid = ReadExample("cleaning-robot.grid");
  return {
      // --- specifications
      {"formula syntax error",
       [](Context& c) { return Create(c, WithSpec("outcome A = F (a &\n")); },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "bad.pref:1:"},
      {"unknown token in a formula",
       [](Context& c) { return Create(c, WithSpec("outcome A = F a $ b\n")); },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "bad.pref:1:"},
      {"formula that is not co-safe",
       [](Context& c) { return Create(c, WithSpec("outcome A = G a\n")); },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "co-safe"},
      {"preference cycle",
       [](Context& c) {
         return Create(c, WithSpec("outcome A = F a\noutcome B = F b\noutcome C = F c\n"
                                   "A > B\nB > C\nC > A\n"));
       },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "cycle"},
      {"strict preference inside an indifference class",
       [](Context& c) {
         return Create(c, WithSpec("outcome A = F a\noutcome B = F b\nA ~ B\nA > B\n"));
       },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "indifferent"},
      {"incomparability stated for an ordered pair",
       [](Context& c) {
         return Create(c, WithSpec("outcome A = F a\noutcome B = F b\nA > B\nA <> B\n"));
       },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "contradicts"},
      {"relation on an undeclared outcome",
       [](Context& c) { return Create(c, WithSpec("outcome A = F a\nC > A\n")); },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "bad.pref:2:"},
      {"outcome declared twice",
       [](Context& c) {
         return Create(c, WithSpec("outcome A = F a\noutcome A = F b\n"));
       },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "bad.pref:2:"},
      {"specification without outcomes",
       [](Context& c) { return Create(c, WithSpec("# nothing\n")); }, C::kInvalidArgument,
       "BAD_SPECIFICATION", "specification.text", "outcome"},
      {"more than 64 outcomes",
       [](Context& c) {
         std::string text;
         for (int i = 0; i < 65; ++i)
           absl::StrAppend(&text, "outcome O", i, " = F p", i, "\n");
         return Create(c, WithSpec(text));
       },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "64"},
      {"authors' format with too few formulas",
       [](Context& c) { return Create(c, WithSpec("prefscltl 3\nF a\nF b\n")); },
       C::kInvalidArgument, "BAD_SPECIFICATION", "specification.text", "bad.pref:"},
      // --- models
      {"no model",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.clear_model();
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_MODEL", "model", "missing model"},
      {"JSON model with a syntax error",
       [](Context& c) { return Create(c, WithJson("{\"states\": [")); },
       C::kInvalidArgument, "BAD_MODEL", "model.json", "model.json"},
      {"JSON model whose probabilities do not sum to 1",
       [](Context& c) {
         return Create(c, WithJson(R"({"propositions": ["a"], "initial": [0], "states": [
             {"labels": ["a"], "choices": [{"action": "go", "transitions": [[0, 0.5]]}]}]})"));
       },
       C::kInvalidArgument, "BAD_MODEL", "model.json", "0.5"},
      {"JSON model with a successor out of range",
       [](Context& c) {
         return Create(c, WithJson(R"({"propositions": [], "initial": [0], "states": [
             {"labels": [], "choices": [{"action": "go", "transitions": [[7, 1]]}]}]})"));
       },
       C::kInvalidArgument, "BAD_MODEL", "model.json", "7"},
      {"gridworld with an unknown keyword",
       [](Context& c) { return Create(c, WithGrid("size 5 5\nteleport 1,1\n")); },
       C::kInvalidArgument, "BAD_MODEL", "model.gridworld", "teleport"},
      {"gridworld with an obstacle on the start",
       [](Context& c) {
         return Create(c, WithGrid("size 3 3\nobstacle 1,1\nstart 1,1\n"));
       },
       C::kInvalidArgument, "BAD_MODEL", "model.gridworld", "1,1"},
      {"gridworld cell outside the grid",
       [](Context& c) { return Create(c, WithGrid("size 3 3\nregion a 9,9\n")); },
       C::kInvalidArgument, "BAD_MODEL", "model.gridworld", "9"},
      {"PRISM transitions with a broken header",
       [](Context& c) {
         return Create(c, WithPrism("two states\n", "0=\"init\"\n0: 0\n"));
       },
       C::kInvalidArgument, "BAD_MODEL", "model.prism", ""},
      {"PRISM model without its label file",
       [](Context& c) { return Create(c, WithPrism("1 1 1\n0 0 0 1\n", "")); },
       C::kInvalidArgument, "BAD_MODEL", "model.prism.lab", "missing file"},
      {"PRISM labels of a state that does not exist",
       [](Context& c) {
         return Create(
             c, WithPrism("1 1 1\n0 0 0 1\n", "0=\"init\" 1=\"goal\"\n0: 0\n5: 1\n"));
       },
       C::kInvalidArgument, "BAD_MODEL", "model.prism", "5"},
      {"model from a blob never uploaded",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_model()->mutable_gridworld()->set_blob_sha256(std::string(64, 'a'));
         return Create(c, r);
       },
       C::kNotFound, "BLOB_NOT_FOUND", "model.gridworld.blob_sha256", "aaaa"},
      {"blob reference that is not a SHA-256",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_model()->mutable_gridworld()->set_blob_sha256("XYZ");
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_MODEL", "model.gridworld.blob_sha256", "SHA-256"},
      {"model above the server's size limit",
       [grid](Context& c) {
         return Create(c, WithGrid(grid + std::string(3 << 20, '#')));
       },
       C::kResourceExhausted, "MODEL_TOO_LARGE", "model", "at most"},
      // --- options
      {"start state outside the model",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->add_starts("x=2,y=1,battery=4");
         r.mutable_options()->add_starts("x=9,y=9,battery=4");
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_STATE", "options.starts[1]", "x=9"},
      {"max_rank out of range",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->set_max_rank(100);
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_OPTIONS", "options.max_rank", "100"},
      {"product limit above the server's",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->set_max_product_states(uint64_t{1} << 40);
         return Create(c, r);
       },
       C::kResourceExhausted, "PRODUCT_TOO_LARGE", "options.max_product_states", "limit"},
      {"product larger than the session allows",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->set_max_product_states(10);
         return Create(c, r);
       },
       C::kResourceExhausted, "PRODUCT_TOO_LARGE", "options.max_product_states", ""},
      {"starts and plan_from_initial_states together",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->add_starts("2,1,4");
         r.mutable_options()->set_plan_from_initial_states(true);
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_OPTIONS", "options.starts", "either"},
      {"unknown session mode",
       [](Context& c) {
         v1::CreateSessionRequest r = RunningExampleRequest();
         r.mutable_options()->set_mode(static_cast<v1::Mode>(42));
         return Create(c, r);
       },
       C::kInvalidArgument, "BAD_OPTIONS", "options.mode", "42"},
      // --- sessions and robots
      {"unknown session",
       [](Context& c) { return c.client->GetSession("s-nope").status(); }, C::kNotFound,
       "SESSION_NOT_FOUND", "session_id", "s-nope"},
      {"delete an unknown session",
       [](Context& c) { return c.client->DeleteSession("s-nope"); }, C::kNotFound,
       "SESSION_NOT_FOUND", "session_id", "s-nope"},
      {"robot id with spaces",
       [](Context& c) { return AddRobot(c, c.session, "bad id!", "2,1,4"); },
       C::kInvalidArgument, "BAD_ROBOT_ID", "robot_id", "letters"},
      {"robot id taken", [](Context& c) { return AddRobot(c, c.session, "r", "2,1,4"); },
       C::kAlreadyExists, "ROBOT_EXISTS", "robot_id", "`r`"},
      {"robot at a half-given state",
       [](Context& c) { return AddRobot(c, c.session, "half", "x=2"); },
       C::kInvalidArgument, "BAD_STATE", "state", ""},
      {"robot outside the session's starts",
       [](Context& c) { return AddRobot(c, c.initial_only, "far", "x=0,y=4,battery=1"); },
       C::kFailedPrecondition, "STATE_NOT_PLANNED", "state", "starts"},
      {"robot in an unknown session",
       [](Context& c) { return AddRobot(c, "s-nope", "r9", "2,1,4"); }, C::kNotFound,
       "SESSION_NOT_FOUND", "session_id", ""},
      {"more robots than the limit",
       [](Context& c) {
         absl::Status s;
         for (int i = 0; i < 5 && s.ok(); ++i) {
           s = AddRobot(c, c.initial_only, absl::StrCat("many-", i), "x=2,y=1,battery=4");
         }
         return s;
       },
       C::kResourceExhausted, "TOO_MANY_ROBOTS", "", "limit of 3 robots"},
      {"unknown robot",
       [](Context& c) { return c.client->GetRobot(c.session, "ghost").status(); },
       C::kNotFound, "ROBOT_NOT_FOUND", "robot_id", "ghost"},
      {"delete an unknown robot",
       [](Context& c) { return c.client->DeleteRobot(c.session, "ghost"); }, C::kNotFound,
       "ROBOT_NOT_FOUND", "robot_id", "ghost"},
      // --- actions
      {"stale sequence number", [](Context& c) { return Act(c, 0, "x=1,y=1,battery=3"); },
       C::kFailedPrecondition, "STALE_SEQUENCE", "seq", "send seq 2"},
      {"skipped sequence number",
       [](Context& c) { return Act(c, 5, "x=1,y=1,battery=3"); }, C::kFailedPrecondition,
       "SKIPPED_SEQUENCE", "seq", "expects seq 2"},
      {"impossible observation",
       [](Context& c) { return Act(c, 2, "x=4,y=4,battery=0"); }, C::kFailedPrecondition,
       "IMPOSSIBLE_OBSERVATION", "state", "probability 0"},
      {"unknown action",
       [](Context& c) { return Act(c, 2, "x=0,y=1,battery=2", "jump"); },
       C::kInvalidArgument, "BAD_ACTION", "action", "jump"},
      {"state that is not a state", [](Context& c) { return Act(c, 2, "hello"); },
       C::kInvalidArgument, "BAD_STATE", "state", "hello"},
      {"state index out of range", [](Context& c) { return Act(c, 2, "99999"); },
       C::kInvalidArgument, "BAD_STATE", "state", "99999"},
      {"stateless answer at an unknown state",
       [](Context& c) { return Act(c, 0, "x=7,y=7,battery=7", "", ""); },
       C::kInvalidArgument, "BAD_STATE", "state", ""},
      {"stream update without a robot",
       [](Context& c) {
         std::unique_ptr<client::ActionStream> stream =
             c.client->OpenActionStream(c.session);
         v1::RobotUpdate u;
         u.set_session_id(c.session);
         u.set_seq(1);
         u.set_state("2,1,4");
         stream->Send(u);
         v1::StreamActionsResponse r;
         if (!stream->Read(r)) return stream->Finish();
         stream->Finish().IgnoreError();
         return r.has_error() ? rpc::FromRpcStatus(r.error()) : absl::OkStatus();
       },
       C::kInvalidArgument, "ROBOT_NOT_FOUND", "robot_id", "robot_id"},
      {"stream update for an unknown session",
       [](Context& c) {
         std::unique_ptr<client::ActionStream> stream = c.client->OpenActionStream();
         v1::RobotUpdate u;
         u.set_session_id("s-nope");
         u.set_robot_id("r");
         u.set_seq(1);
         stream->Send(u);
         v1::StreamActionsResponse r;
         if (!stream->Read(r)) return stream->Finish();
         stream->Finish().IgnoreError();
         return r.has_error() ? rpc::FromRpcStatus(r.error()) : absl::OkStatus();
       },
       C::kNotFound, "SESSION_NOT_FOUND", "session_id", "s-nope"},
      // --- authentication
      {"no token", [](Context& c) { return c.anonymous->GetServerStatus().status(); },
       C::kUnauthenticated, "UNAUTHENTICATED", "", "missing"},
      {"unknown token", [](Context& c) { return WithAuthorization(c, "Bearer wrong"); },
       C::kUnauthenticated, "UNAUTHENTICATED", "", "unknown bearer token"},
      {"not a bearer token",
       [](Context& c) { return WithAuthorization(c, "Basic dXNlcg=="); },
       C::kUnauthenticated, "UNAUTHENTICATED", "", "Bearer"},
      // --- uploads
      {"truncated upload",
       [](Context& c) {
         return RawUpload(c, true, server::Sha256Hex(std::string(100, 'x')), 100,
                          {std::string(50, 'x')});
       },
       C::kFailedPrecondition, "SIZE_MISMATCH", "", "50 of 100"},
      {"upload whose bytes do not match the hash",
       [](Context& c) {
         return RawUpload(c, true, server::Sha256Hex("something else"), 10,
                          {std::string(10, 'y')});
       },
       C::kFailedPrecondition, "SHA_MISMATCH", "header.sha256", "hash to"},
      {"upload without a header",
       [](Context& c) { return RawUpload(c, false, "", 0, {"data"}); },
       C::kInvalidArgument, "BAD_UPLOAD", "header", "first message"},
      {"upload announcing more than the limit",
       [](Context& c) {
         return RawUpload(c, true, std::string(64, 'b'), uint64_t{1} << 40, {});
       },
       C::kResourceExhausted, "MODEL_TOO_LARGE", "header.size", "at most"},
      {"upload sending more than announced",
       [](Context& c) {
         return RawUpload(c, true, std::string(64, 'c'), 4, {"12", "345"});
       },
       C::kFailedPrecondition, "SIZE_MISMATCH", "", "more than"},
      {"upload with a malformed hash",
       [](Context& c) { return RawUpload(c, true, "ABC", 3, {"abc"}); },
       C::kInvalidArgument, "BAD_UPLOAD", "header.sha256", "SHA-256"},
      // --- exports and comparisons
      {"comparison with an unknown outcome",
       [](Context& c) {
         v1::CompareOutcomesRequest r;
         r.set_session_id(c.session);
         r.add_a("B");
         r.add_b("Z");
         return c.client->CompareOutcomes(r).status();
       },
       C::kInvalidArgument, "UNKNOWN_OUTCOME", "b[0]", "`Z`"},
      {"export in an unknown format",
       [](Context& c) {
         return c.client->ExportAutomaton(c.session, static_cast<v1::ExportFormat>(9))
             .status();
       },
       C::kInvalidArgument, "BAD_FORMAT", "format", "9"},
      // --- time
      {"solve beyond the call's deadline",
       [](Context& c) {
         client::ClientOptions o = c.server->ClientOptionsFor(kToken);
         o.session_deadline = std::chrono::milliseconds(300);
         auto impatient = client::Client::Connect(o).value();
         return impatient
             ->CreateSession(WithGrid("size 300 300\nbattery 20\nregion a 1,1\n"
                                      "region b 250,250\nregion e 0,0\n"))
             .status();
       },
       C::kDeadlineExceeded, "", "", ""},
  };
}

TEST(BadInputTest, EveryMalformedRequestGetsItsCodeAndDetailsAndTheServerStaysHealthy) {
  const std::string dir = MakeTempDir("bad-input");
  std::ofstream(dir + "/tokens") << kToken << " catalogue\n";
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(
      dir, {"--store=sqlite:" + dir + "/store.db", "--tokens=" + dir + "/tokens",
            "--max-model-mb=1", "--max-robots=3"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = (*server)->Connect(kToken).value();
  auto anonymous = (*server)->Connect().value();
  Context c{client.get(), anonymous.get(), server->get(), "", ""};
  absl::StatusOr<v1::Session> s = client->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(s.ok()) << s.status();
  c.session = s->id();
  v1::CreateSessionRequest initial = RunningExampleRequest();
  initial.mutable_options()->set_plan_from_initial_states(true);
  s = client->CreateSession(initial);
  ASSERT_TRUE(s.ok()) << s.status();
  c.initial_only = s->id();
  ASSERT_TRUE(AddRobot(c, c.session, "r", "x=2,y=1,battery=4").ok());
  ASSERT_TRUE(Act(c, 1, "x=1,y=1,battery=3", "west").ok());

  const std::vector<Case> cases = Catalogue();
  EXPECT_GE(cases.size(), 40u);
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    const absl::Status got = k.call(c);
    EXPECT_EQ(got.code(), k.code) << got;
    if (!k.reason.empty()) {
      EXPECT_EQ(rpc::ReasonOf(got), k.reason) << got;
    }
    if (!k.field.empty()) {
      EXPECT_EQ(rpc::FieldOf(got), k.field) << got;
    }
    EXPECT_THAT(std::string(got.message()), HasSubstr(k.message));
  }
  // The skipped-sequence error says where to resume.
  const absl::Status skipped = Act(c, 9, "x=0,y=1,battery=2");
  EXPECT_EQ(rpc::MetadataOf(skipped, "expected_seq"), "2");

  // Still healthy, still answering, nothing corrupted: the robot is where it was.
  auto health = grpc::health::v1::Health::NewStub(client->channel());
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckResponse response;
  ASSERT_TRUE(
      health->Check(&context, grpc::health::v1::HealthCheckRequest(), &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  absl::StatusOr<v1::Robot> robot = client->GetRobot(c.session, "r");
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->seq(), 1u);
  EXPECT_EQ(robot->decision().state(), "(x=1,y=1,battery=3)");
  EXPECT_TRUE(Act(c, 2, "x=0,y=1,battery=2", "west").ok());
  absl::StatusOr<v1::ServerStatus> status = client->GetServerStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->sessions(), 2u);
}

}  // namespace
}  // namespace opportune::testing
