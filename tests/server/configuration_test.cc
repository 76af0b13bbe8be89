// What operators rely on besides the RPCs: server reflection, environment overrides of
// flags, JSON-lines logs that carry session and robot ids, and `--help`.
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "absl/strings/str_split.h"
#include "core/util/text_file.h"
#include "gmock/gmock.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "proto/status_details.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;
namespace reflection = grpc::reflection::v1alpha;

TEST(ConfigurationTest, ReflectionListsAndDescribesTheServices) {
  const std::string dir = MakeTempDir("reflection");
  auto server = ServerProcess::Start(dir, {"--store=memory"});
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = (*server)->Connect().value();
  auto stub = reflection::ServerReflection::NewStub(client->channel());
  grpc::ClientContext context;
  auto stream = stub->ServerReflectionInfo(&context);
  reflection::ServerReflectionRequest request;
  request.set_list_services("");
  ASSERT_TRUE(stream->Write(request));
  reflection::ServerReflectionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  std::vector<std::string> names;
  for (const auto& s : response.list_services_response().service())
    names.push_back(s.name());
  EXPECT_THAT(names, Contains("opportune.v1.Planner"));
  EXPECT_THAT(names, Contains("grpc.health.v1.Health"));

  request.set_file_containing_symbol("opportune.v1.Planner");
  ASSERT_TRUE(stream->Write(request));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_GT(response.file_descriptor_response().file_descriptor_proto_size(), 0);
  google::protobuf::FileDescriptorProto file;
  ASSERT_TRUE(
      file.ParseFromString(response.file_descriptor_response().file_descriptor_proto(0)));
  EXPECT_EQ(file.package(), "opportune.v1");
  ASSERT_EQ(file.service_size(), 1);
  std::vector<std::string> methods;
  for (const auto& m : file.service(0).method()) methods.push_back(m.name());
  EXPECT_THAT(methods, Contains("StreamActions"));
  EXPECT_THAT(methods, Contains("CreateSession"));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST(ConfigurationTest, EnvironmentOverridesFlagsAndLogsAreJsonLinesWithIds) {
  const std::string dir = MakeTempDir("environment");
  // The environment sets a limit and JSON logs; the child inherits it.
  setenv("OPPORTUNE_MAX_ROBOTS", "1", 1);
  setenv("OPPORTUNE_LOG_JSON", "true", 1);
  auto server = ServerProcess::Start(dir, {"--store=memory", "--log-level=info"});
  unsetenv("OPPORTUNE_MAX_ROBOTS");
  unsetenv("OPPORTUNE_LOG_JSON");
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = (*server)->Connect().value();
  absl::StatusOr<v1::Session> session = client->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok()) << session.status();
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("only");
  create.set_state("2,1,4");
  ASSERT_TRUE(client->CreateRobot(create).ok());
  create.set_robot_id("second");
  const absl::Status refused = client->CreateRobot(create).status();
  EXPECT_EQ(rpc::ReasonOf(refused), "TOO_MANY_ROBOTS");
  v1::GetActionRequest act;
  act.set_session_id(session->id());
  act.set_robot_id("only");
  act.set_seq(7);
  act.set_state("2,1,4");
  EXPECT_FALSE(client->GetAction(act).ok());
  const std::string log_file = (*server)->log_file();
  server->reset();

  std::string log;
  ASSERT_TRUE(ReadTextFile(log_file, log).ok());
  int lines = 0;
  bool saw_robot = false;
  for (absl::string_view line : absl::StrSplit(log, '\n', absl::SkipEmpty())) {
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "not JSON: " << line;
    EXPECT_TRUE(j.contains("time") && j.contains("level") && j.contains("message"))
        << line;
    const std::string message = j.value("message", "");
    saw_robot =
        saw_robot || (message.find("session=" + session->id()) != std::string::npos &&
                      message.find("robot=only") != std::string::npos &&
                      message.find("SKIPPED_SEQUENCE") != std::string::npos);
    ++lines;
  }
  EXPECT_GE(lines, 3);
  EXPECT_TRUE(saw_robot) << log;
}

TEST(ConfigurationTest, HelpListsEveryFlagAndBadFlagsFailToStart) {
  const std::string command = std::string(OPPORTUNE_SERVER_BINARY) + " --help 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) out.append(buffer, n);
  EXPECT_EQ(pclose(pipe), 0);
  for (const char* flag :
       {"--listen", "--store", "--tokens", "--tls-cert", "--tls-client-ca",
        "--metrics-listen", "--max-model-mb", "--max-product-states",
        "--max-solve-memory-mb", "OPPORTUNE_MAX_SOLVE_MEMORY_MB", "--max-memory-mb",
        "OPPORTUNE_MAX_MEMORY_MB", "--keepalive-time-ms", "--drain-seconds",
        "--solver-threads", "--log-json"}) {
    EXPECT_THAT(out, HasSubstr(flag));
  }
  EXPECT_THAT(out, HasSubstr("OPPORTUNE_LISTEN"));
  const std::string dir = MakeTempDir("bad-flags");
  EXPECT_FALSE(ServerProcess::Start(dir, {"--store=postgres://nowhere"}).ok());
  EXPECT_FALSE(ServerProcess::Start(dir, {"--solver-threads=-1"}).ok());
  EXPECT_FALSE(ServerProcess::Start(dir, {"--max-solve-memory-mb=0"}).ok());
  // The process's memory budget as given, reported by GetServerStatus.
  {
    absl::StatusOr<std::unique_ptr<ServerProcess>> budgeted =
        ServerProcess::Start(dir, {"--store=memory", "--max-memory-mb=64"});
    ASSERT_TRUE(budgeted.ok()) << budgeted.status();
    absl::StatusOr<v1::ServerStatus> status =
        (*budgeted)->Connect().value()->GetServerStatus();
    ASSERT_TRUE(status.ok()) << status.status();
    EXPECT_EQ(status->memory_budget_bytes(), uint64_t{64} << 20);
  }
  std::ofstream(dir + "/tokens") << "only-a-token\n";
  EXPECT_FALSE(ServerProcess::Start(dir, {"--tokens=" + dir + "/tokens"}).ok());
}

}  // namespace
}  // namespace opportune::testing
