// The `opportune` subcommands that talk to a server, run as a user runs them.
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;

struct Result {
  int status = -1;
  std::string out;
};

Result RunCli(const std::string& args) {
  const std::string command = absl::StrCat(OPPORTUNE_CLI_BINARY, " ", args, " 2>&1");
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) r.out.append(buffer, n);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// Each test its own server (in memory: the counts the first test checks are its own).
class CliRemoteTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<ServerProcess>> s =
        ServerProcess::Start(MakeTempDir("cli"), {"--store=memory"});
    ASSERT_TRUE(s.ok()) << s.status();
    server_ = *std::move(s);
    at_ = " --server " + server_->target();
  }

  std::unique_ptr<ServerProcess> server_;
  std::string at_;  // the CLI's flag naming the server
  const std::string examples_ = absl::StrCat(OPPORTUNE_SOURCE_DIR, "/examples/");
};

TEST_F(CliRemoteTest, SessionsRobotsActionsFleetsExportsAndHealth) {
  Result r = RunCli("health" + at_);
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out, "SERVING\n");
  r = RunCli(absl::StrCat("session create ", examples_, "cleaning-robot.grid --spec ",
                          examples_, "po1.pref --positive -q", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string session(absl::StripTrailingAsciiWhitespace(r.out));
  EXPECT_THAT(session, ::testing::StartsWith("s-"));

  r = RunCli(absl::StrCat("act ", session, " --state x=2,y=1,battery=4 --positive", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("rule:        SASI"));
  EXPECT_THAT(r.out, HasSubstr("do:          west"));
  r = RunCli(absl::StrCat("robot add ", session, " --id cli-robot --state 2,1,4", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  r = RunCli(absl::StrCat("act ", session,
                          " --robot cli-robot --seq 1 --state 1,1,3 --action west", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("seq 1"));
  r = RunCli(
      absl::StrCat("act ", session, " --robot cli-robot --seq 3 --state 0,1,2", at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("[SKIPPED_SEQUENCE] (field seq)"));

  r = RunCli(absl::StrCat("fleet ", session, " ", examples_,
                          "cleaning-robot.grid --state 2,1,4 --robots 3 --steps 5 -q",
                          at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("3 robots, 5 steps each; final nodes:"));
  r = RunCli(absl::StrCat("export ", session, " --format hoa", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("HOA: v1"));
  r = RunCli("session list" + at_);
  EXPECT_THAT(r.out, HasSubstr(session));
  r = RunCli("session list --page-size 1" + at_);
  EXPECT_THAT(r.out, HasSubstr(session));
  // Every robot by id, in pages of 3 (the fleet's three and cli-robot).
  r = RunCli(absl::StrCat("robot list ", session, " --page-size 3", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 4) << r.out;
  EXPECT_THAT(r.out, ::testing::StartsWith("cli-robot  seq 1  at (x=1,y=1,battery=3)"));
  EXPECT_THAT(r.out, HasSubstr("\nfleet-1-0  seq "));
  EXPECT_THAT(r.out, HasSubstr("\nfleet-1-2  seq "));
  r = RunCli(absl::StrCat("robot list ", session, " --page-size 0", at_));
  EXPECT_EQ(r.status, 1) << r.out;  // a usage error
  r = RunCli("status" + at_);
  EXPECT_THAT(r.out, HasSubstr("sessions: 1, robots: 4"));
  r = RunCli(absl::StrCat("session delete ", session, at_));
  EXPECT_EQ(r.status, 0) << r.out;
  r = RunCli(absl::StrCat("session get ", session, at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("NOT_FOUND"));
  r = RunCli(absl::StrCat("session create ", examples_, "cleaning-robot.grid --spec ",
                          examples_, "cleaning-robot.grid", at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("[BAD_SPECIFICATION] (field specification.text)"));

  server_.reset();  // drains and stops
  r = RunCli("health" + at_);
  EXPECT_EQ(r.status, 1);
}

// `robot add --request-id`: the same command again (a retry after a lost reply) prints
// the robot it created instead of failing with ROBOT_EXISTS.
TEST_F(CliRemoteTest, ARobotAddRetriedWithItsRequestIdAnswersTheRobotItMade) {
  Result r =
      RunCli(absl::StrCat("session create ", examples_, "cleaning-robot.grid --spec ",
                          examples_, "po2.pref -q", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string session(absl::StripTrailingAsciiWhitespace(r.out));
  const std::string add =
      absl::StrCat("robot add ", session, " --state x=2,y=3,battery=3");
  const std::string id = " --request-id 7c9e6679-7425-40de-944b-e07fc1f90ae7";

  const Result first = RunCli(absl::StrCat(add, " --id once", id, at_));
  ASSERT_EQ(first.status, 0) << first.out;
  EXPECT_THAT(first.out,
              ::testing::StartsWith("robot once at (x=2,y=3,battery=3) (seq 0"));
  EXPECT_THAT(first.out, HasSubstr("do:          north"));
  r = RunCli(absl::StrCat(add, " --id once", id, at_));
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out, first.out);  // the same robot, the same decision
  // Without --id the server names the robot after the request id: the retry finds it.
  const Result named = RunCli(absl::StrCat(add, " --request-id named-1", at_));
  ASSERT_EQ(named.status, 0) << named.out;
  EXPECT_THAT(named.out, ::testing::StartsWith("robot robot-"));
  r = RunCli(absl::StrCat(add, " --request-id named-1", at_));
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out, named.out);
  r = RunCli(absl::StrCat("robot list ", session, at_));
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 2) << r.out;

  // Another creation under the same request id is no retry.
  r = RunCli(absl::StrCat("robot add ", session, " --id once --state x=2,y=1,battery=4",
                          id, at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("ALREADY_EXISTS"));
  EXPECT_THAT(r.out, HasSubstr("[ROBOT_EXISTS] (field robot_id)"));
  r = RunCli(absl::StrCat(add, " --request-id bad/id", at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("INVALID_ARGUMENT"));
  EXPECT_THAT(r.out, HasSubstr("[BAD_REQUEST_ID] (field request_id)"));
}

// The lines of `out` that start with `prefix` (after indentation).
std::vector<std::string> LinesStartingWith(const std::string& out,
                                           absl::string_view prefix) {
  std::vector<std::string> lines;
  for (absl::string_view line : absl::StrSplit(out, '\n')) {
    if (absl::StartsWith(absl::StripLeadingAsciiWhitespace(line), prefix)) {
      lines.emplace_back(line);
    }
  }
  return lines;
}

TEST_F(CliRemoteTest, QuantitativeOpportunismAnswersAsThePlannerOffline) {
  const std::string files =
      absl::StrCat(examples_, "cleaning-robot.grid --spec ", examples_, "po2.pref");

  Result r = RunCli(absl::StrCat("session create ", files,
                                 " --opportunism max-probability --probabilities", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("p* in [1.000000, 1.000000]"));  // initial state: SASI
  const std::string session(
      absl::StripTrailingAsciiWhitespace(r.out.substr(r.out.rfind("s-"))));
  const Result remote = RunCli(
      absl::StrCat("act ", session, " --state x=0,y=0,battery=2 --probabilities", at_));
  ASSERT_EQ(remote.status, 0) << remote.out;
  EXPECT_THAT(remote.out, HasSubstr("do:          north"));
  EXPECT_THAT(remote.out, HasSubstr("p*:          0.500000 (in [0.500000, 0.500000])"));
  const Result local = RunCli(absl::StrCat("plan ", files,
                                           " --state x=0,y=0,battery=2 --probabilities "
                                           "--opportunism max-probability"));
  ASSERT_EQ(local.status, 0) << local.out;
  for (const char* line : {"p*:", "p*_W:", "do:", "why:"}) {
    EXPECT_EQ(LinesStartingWith(remote.out, line), LinesStartingWith(local.out, line))
        << line;
    EXPECT_EQ(LinesStartingWith(remote.out, line).size(), 1u) << line;
  }

  r = RunCli(absl::StrCat("session create ", files, " --positive -q", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string qualitative(absl::StripTrailingAsciiWhitespace(r.out));
  r = RunCli(absl::StrCat("robot add ", qualitative,
                          " --state x=0,y=0,battery=2 --opportunism max-probability",
                          at_));
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.out, HasSubstr("[PROBABILITIES_NOT_COMPUTED] (field mode)"));
  r = RunCli(absl::StrCat("act ", qualitative, " --state x=0,y=0,battery=2", at_));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("do:          east"));
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("p*")));
}

}  // namespace
}  // namespace opportune::testing
