// Quantitative opportunism through the service: sessions in the
// max-probability mode answer as the offline executor does, decisions carry p* with
// certified bounds and, when asked, p*_W per node; sessions refuse what they do not
// compute, before anything is applied; the plan cache keeps solutions with and without
// probabilities apart.
#include <cmath>
#include <limits>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/planning/solve_memory.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "tests/server/server_process.h"
#include "tests/server/suite_server.h"
#include "tests/support/gridworld_families.h"
#include "tests/support/running_example.h"

namespace opportune::testing {
namespace {

class ProbabilitiesServiceTest : public SuiteServerTest<ProbabilitiesServiceTest> {
 protected:
  static void SetUpTestSuite() {
    StartServer({"--store=sqlite:" + MakeSuiteDir("probabilities") + "/store.db"});
  }
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(SuiteServerTest::SetUp());
    absl::StatusOr<std::unique_ptr<client::Client>> c = server().Connect();
    ASSERT_TRUE(c.ok()) << c.status();
    client_ = *std::move(c);
  }

  absl::StatusOr<v1::Session> Create(const std::string& spec, v1::Mode mode,
                                     bool improvement, bool per_node,
                                     double epsilon = 0) {
    v1::CreateSessionRequest request = RunningExampleRequest(spec);
    request.mutable_options()->set_mode(mode);
    request.mutable_options()->set_improvement_probabilities(improvement);
    request.mutable_options()->set_node_probabilities(per_node);
    request.mutable_options()->set_probability_epsilon(epsilon);
    return client_->CreateSession(request);
  }

  std::unique_ptr<client::Client> client_;
};

// The decision the server sent against the offline executor's at the same product
// state: every field, then p* and p*_W read off the offline plan's own results.
void ExpectDecision(const v1::Decision& got, const planning::Plan& plan,
                    const planning::Decision& want, bool per_node,
                    const std::string& where) {
  v1::Decision qualitative_part = got;
  qualitative_part.clear_improvement_probability();
  qualitative_part.clear_node_probabilities();
  v1::Decision expected = server::DecisionToProto(plan, want);
  expected.clear_improvement_probability();
  EXPECT_EQ(qualitative_part.SerializeAsString(), expected.SerializeAsString()) << where;

  const planning::MaxReachabilityResult& best = *plan.improvement_probability();
  const planning::StateIndex v = want.product_state;
  ASSERT_TRUE(got.has_improvement_probability()) << where;
  EXPECT_EQ(got.improvement_probability().lower(), best.lo[v]) << where;
  EXPECT_EQ(got.improvement_probability().upper(), best.hi[v]) << where;
  EXPECT_LE(got.improvement_probability().upper() - got.improvement_probability().lower(),
            1e-6)
      << where;
  // The identities of the definitions: SASI states have p* = 1, states without any
  // possible improvement p* = 0.
  if (want.rule == planning::Rule::kSasi) {
    EXPECT_EQ(got.improvement_probability().lower(), 1.0) << where;
  }
  if (want.improvement_targets.empty()) {
    EXPECT_EQ(got.improvement_probability().upper(), 0.0) << where;
  }
  if (!per_node) {
    EXPECT_EQ(got.node_probabilities_size(), 0) << where;
    return;
  }
  ASSERT_EQ(got.node_probabilities_size(),
            static_cast<int>(want.improvement_targets.size()))
      << where;
  for (size_t i = 0; i < want.improvement_targets.size(); ++i) {
    const int w = want.improvement_targets[i];
    const v1::NodeProbability& n = got.node_probabilities(static_cast<int>(i));
    EXPECT_EQ(n.node(), plan.NodeName(w)) << where;
    EXPECT_EQ(n.probability().lower(), (*plan.node_probabilities())[size_t(w)].lo[v])
        << where;
    EXPECT_EQ(n.probability().upper(), (*plan.node_probabilities())[size_t(w)].hi[v])
        << where;
    // Never above p*: reaching a state that secures W is an improvement. (It may be 0:
    // a target is a node some path visits, W's region is where it is secured.)
    EXPECT_LE(n.probability().lower(), got.improvement_probability().upper()) << where;
  }
}

// An update as a unary request (v1::GetActionRequest) or a stream's (v1::RobotUpdate):
// the two messages share these fields.
template <typename Update>
Update UpdateOf(const std::string& session, const std::string& robot, uint64_t seq,
                const std::string& state, const std::string& action, bool per_node) {
  Update update;
  update.set_session_id(session);
  update.set_robot_id(robot);
  update.set_seq(seq);
  update.set_state(state);
  update.set_action(action);
  update.set_with_node_probabilities(per_node);
  return update;
}

v1::GetActionRequest FreshStartAt(const std::string& session, const std::string& state,
                                  bool per_node) {
  v1::GetActionRequest request;
  request.set_session_id(session);
  request.set_state(state);
  request.set_with_node_probabilities(per_node);
  return request;
}

TEST_F(ProbabilitiesServiceTest, MaxProbabilitySessionsAnswerLikeTheOfflineExecutor) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    absl::StatusOr<v1::Session> session =
        Create(spec, v1::MODE_MAX_PROBABILITY, false, /*per_node=*/true);
    ASSERT_TRUE(session.ok()) << session.status();
    ASSERT_EQ(session->initial_size(), 1);
    EXPECT_TRUE(session->initial(0).has_improvement_probability());
    const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan(spec, true);
    for (mdp::StateIndex s = 0; s < plan->model().num_states(); ++s) {
      planning::Executor executor(plan, planning::Mode::kMaxProbability);
      const planning::Decision want = executor.Start(s).value();
      for (bool per_node : {false, true}) {
        absl::StatusOr<v1::ActionResponse> got = client_->GetAction(
            FreshStartAt(session->id(), plan->model().StateName(s), per_node));
        ASSERT_TRUE(got.ok()) << got.status();
        ExpectDecision(got->decision(), *plan, want, per_node,
                       absl::StrCat(spec, " at ", plan->model().StateName(s)));
      }
    }
  }
}

// The README's table, from exact fractions: p* of the cleaning robot and the action
// the max-probability executor takes where it differs from the qualitative one.
TEST_F(ProbabilitiesServiceTest, RunningExampleProbabilitiesAreTheExactOnes) {
  struct Row {
    const char* spec;
    const char* state;
    double p;
    const char* action;
  };
  const Row rows[] = {
      // Ties of p* go to SPI's action: north is as good as west here.
      {"po1.pref", "x=3,y=0,battery=4", 1.0 / 2, "west"},
      {"po1.pref", "x=4,y=0,battery=3", 1.0 / 6, "west"},
      {"po1.pref", "x=4,y=0,battery=4", 7.0 / 12, "west"},
      {"po1.pref", "x=2,y=1,battery=2", 5.0 / 6, "west"},
      {"po2.pref", "x=0,y=0,battery=2", 1.0 / 2, "north"},
      {"po2.pref", "x=2,y=1,battery=2", 11.0 / 18, "north"},
      {"po2.pref", "x=2,y=1,battery=4", 1, "north"},
  };
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    absl::StatusOr<v1::Session> session =
        Create(spec, v1::MODE_MAX_PROBABILITY, false, false);
    ASSERT_TRUE(session.ok()) << session.status();
    for (const Row& row : rows) {
      if (row.spec != spec) continue;
      absl::StatusOr<v1::ActionResponse> got =
          client_->GetAction(FreshStartAt(session->id(), row.state, false));
      ASSERT_TRUE(got.ok()) << got.status();
      const v1::ProbabilityBounds& p = got->decision().improvement_probability();
      EXPECT_LE(p.lower(), row.p) << spec << " " << row.state;
      EXPECT_GE(p.upper(), row.p) << spec << " " << row.state;
      EXPECT_EQ(got->decision().action(), row.action) << spec << " " << row.state;
    }
  }
}

TEST_F(ProbabilitiesServiceTest,
       RobotsFollowTheOfflineExecutorAndRepliesCarryWhatIsAsked) {
  absl::StatusOr<v1::Session> session =
      Create("po1.pref", v1::MODE_MAX_PROBABILITY, false, /*per_node=*/true);
  ASSERT_TRUE(session.ok()) << session.status();
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po1.pref", true);
  const mdp::Mdp& m = plan->model();
  std::mt19937_64 rng(22);
  for (int episode = 0; episode < 12; ++episode) {
    // Starting everywhere, so that SPI states (where the two modes differ) are met.
    const mdp::StateIndex start = static_cast<mdp::StateIndex>(rng() % m.num_states());
    planning::Executor local(plan, planning::Mode::kMaxProbability);
    planning::Decision d = local.Start(start).value();
    v1::CreateRobotRequest create;
    create.set_session_id(session->id());
    create.set_robot_id(absl::StrCat("gambler-", episode));
    create.set_state(m.StateName(start));
    create.set_with_node_probabilities(episode % 2 == 0);
    absl::StatusOr<v1::Robot> robot = client_->CreateRobot(create);
    ASSERT_TRUE(robot.ok()) << robot.status();
    EXPECT_EQ(robot->mode(), v1::MODE_UNSPECIFIED);  // the session's: max-probability
    ExpectDecision(robot->decision(), *plan, d, episode % 2 == 0, "start");
    std::unique_ptr<client::ActionStream> stream =
        client_->OpenActionStream(session->id());
    for (uint64_t seq = 1; seq <= 10; ++seq) {
      const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
      const mdp::StateIndex s = m.successor(
          m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c)));
      d = local.Observe(s, m.action(c)).value();
      const std::string where = absl::StrCat("episode ", episode, " seq ", seq);
      const bool per_node = rng() % 2 == 0;
      if (seq % 2 == 1) {  // unary, then the same update again asking the other way
        v1::GetActionRequest update = UpdateOf<v1::GetActionRequest>(
            session->id(), create.robot_id(), seq, m.StateName(s), m.action(c), per_node);
        absl::StatusOr<v1::ActionResponse> got = client_->GetAction(update);
        ASSERT_TRUE(got.ok()) << got.status();
        EXPECT_FALSE(got->replayed());
        ExpectDecision(got->decision(), *plan, d, per_node, where);
        update.set_with_node_probabilities(!per_node);
        absl::StatusOr<v1::ActionResponse> again = client_->GetAction(update);
        ASSERT_TRUE(again.ok()) << again.status();
        EXPECT_TRUE(again->replayed()) << where;
        ExpectDecision(again->decision(), *plan, d, !per_node, where + " (replayed)");
      } else {  // on the action stream
        const v1::RobotUpdate update = UpdateOf<v1::RobotUpdate>(
            session->id(), create.robot_id(), seq, m.StateName(s), m.action(c), per_node);
        ASSERT_TRUE(stream->Send(update));
        v1::StreamActionsResponse answer;
        ASSERT_TRUE(stream->Read(answer));
        ASSERT_TRUE(answer.has_action()) << answer.error().message();
        ExpectDecision(answer.action().decision(), *plan, d, per_node,
                       where + " (stream)");
      }
    }
    EXPECT_TRUE(stream->Finish().ok());
  }
}

TEST_F(ProbabilitiesServiceTest, SessionsRefuseWhatTheyDoNotComputeAndApplyNothing) {
  absl::StatusOr<v1::Session> qualitative =
      Create("po2.pref", v1::MODE_ALLOW_POSITIVE, false, false);
  ASSERT_TRUE(qualitative.ok()) << qualitative.status();
  EXPECT_FALSE(qualitative->initial(0).has_improvement_probability());
  absl::StatusOr<v1::ActionResponse> fresh =
      client_->GetAction(FreshStartAt(qualitative->id(), "x=0,y=0,battery=2", false));
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  EXPECT_FALSE(fresh->decision().has_improvement_probability());
  EXPECT_EQ(fresh->decision().node_probabilities_size(), 0);

  // The mode needs p*: refused for a robot, a stateless answer and a session-less one.
  v1::CreateRobotRequest create;
  create.set_session_id(qualitative->id());
  create.set_robot_id("r");
  create.set_state("x=0,y=0,battery=2");
  create.set_mode(v1::MODE_MAX_PROBABILITY);
  absl::StatusOr<v1::Robot> refused = client_->CreateRobot(create);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(rpc::ReasonOf(refused.status()), "PROBABILITIES_NOT_COMPUTED");
  EXPECT_EQ(rpc::FieldOf(refused.status()), "mode");
  v1::GetActionRequest stateless =
      FreshStartAt(qualitative->id(), "x=0,y=0,battery=2", false);
  stateless.set_mode(v1::MODE_MAX_PROBABILITY);
  EXPECT_EQ(rpc::ReasonOf(client_->GetAction(stateless).status()),
            "PROBABILITIES_NOT_COMPUTED");
  stateless.set_mode(static_cast<v1::Mode>(7));
  EXPECT_EQ(rpc::ReasonOf(client_->GetAction(stateless).status()), "BAD_OPTIONS");

  // Per-node values asked of a session without them: refused, and the update is not
  // applied (the robot stays at seq 0, the same update then applies).
  create.set_mode(v1::MODE_UNSPECIFIED);
  create.set_with_node_probabilities(true);
  EXPECT_EQ(rpc::ReasonOf(client_->CreateRobot(create).status()),
            "NODE_PROBABILITIES_NOT_COMPUTED");
  create.set_with_node_probabilities(false);
  ASSERT_TRUE(client_->CreateRobot(create).ok());
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  const mdp::ChoiceIndex c = m.choice_begin(mdp::ParseState(m, create.state()).value());
  v1::GetActionRequest update = UpdateOf<v1::GetActionRequest>(
      qualitative->id(), "r", 1, m.StateName(m.successor(m.transition_begin(c))),
      m.action(c), /*per_node=*/true);
  absl::StatusOr<v1::ActionResponse> asked = client_->GetAction(update);
  EXPECT_EQ(asked.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(rpc::ReasonOf(asked.status()), "NODE_PROBABILITIES_NOT_COMPUTED");
  EXPECT_EQ(rpc::FieldOf(asked.status()), "with_node_probabilities");
  EXPECT_EQ(client_->GetRobot(qualitative->id(), "r")->seq(), 0u);
  update.set_with_node_probabilities(false);
  absl::StatusOr<v1::ActionResponse> applied = client_->GetAction(update);
  ASSERT_TRUE(applied.ok()) << applied.status();
  EXPECT_FALSE(applied->replayed());

  // Options out of range, each named.
  for (double epsilon : {-1.0, 0.5, 1e-12, std::numeric_limits<double>::quiet_NaN(),
                         std::numeric_limits<double>::infinity()}) {
    absl::StatusOr<v1::Session> bad =
        Create("po2.pref", v1::MODE_MAX_PROBABILITY, false, false, epsilon);
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument) << epsilon;
    EXPECT_EQ(rpc::FieldOf(bad.status()), "options.probability_epsilon") << epsilon;
  }
  absl::StatusOr<v1::Session> bad_mode =
      Create("po2.pref", static_cast<v1::Mode>(4), false, false);
  EXPECT_EQ(rpc::FieldOf(bad_mode.status()), "options.mode");
}

TEST_F(ProbabilitiesServiceTest, QualitativeSessionsCanAskForProbabilitiesAndTheirWidth) {
  // p* without the mode: positive-mode robots see it; a robot may choose the mode.
  absl::StatusOr<v1::Session> session =
      Create("po2.pref", v1::MODE_ALLOW_POSITIVE, /*improvement=*/true, false, 1e-3);
  ASSERT_TRUE(session.ok()) << session.status();
  absl::StatusOr<v1::ActionResponse> fresh =
      client_->GetAction(FreshStartAt(session->id(), "x=0,y=0,battery=2", false));
  ASSERT_TRUE(fresh.ok()) << fresh.status();
  const v1::Decision& d = fresh->decision();
  EXPECT_EQ(d.rule(), v1::RULE_SPI);
  EXPECT_EQ(d.action(), "east");  // the qualitative canonical SPI action
  ASSERT_TRUE(d.has_improvement_probability());
  EXPECT_LE(d.improvement_probability().lower(), 0.5);
  EXPECT_GE(d.improvement_probability().upper(), 0.5);
  EXPECT_LE(d.improvement_probability().upper() - d.improvement_probability().lower(),
            1e-3);
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("bettor");
  create.set_state("x=0,y=0,battery=2");
  create.set_mode(v1::MODE_MAX_PROBABILITY);
  absl::StatusOr<v1::Robot> robot = client_->CreateRobot(create);
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->mode(), v1::MODE_MAX_PROBABILITY);
  EXPECT_EQ(robot->decision().action(), "north");
  EXPECT_THAT(robot->decision().explanation(),
              ::testing::HasSubstr("probability in [0.500000, 0.500000]"));
}

TEST_F(ProbabilitiesServiceTest,
       ThePlanCacheKeepsSolutionsWithAndWithoutProbabilitiesApart) {
  // A qualitative solution first: a max-probability session must not take it.
  ASSERT_TRUE(Create("po1.pref", v1::MODE_ALMOST_SURE_ONLY, false, false).ok());
  absl::StatusOr<v1::Session> first =
      Create("po1.pref", v1::MODE_MAX_PROBABILITY, true, false);
  ASSERT_TRUE(first.ok()) << first.status();
  absl::StatusOr<v1::ActionResponse> d =
      client_->GetAction(FreshStartAt(first->id(), "x=4,y=0,battery=4", false));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_TRUE(d->decision().has_improvement_probability());
  // Per-node values are another solution again; the same options share one.
  absl::StatusOr<v1::Session> per_node =
      Create("po1.pref", v1::MODE_MAX_PROBABILITY, true, true);
  ASSERT_TRUE(per_node.ok()) << per_node.status();
  EXPECT_TRUE(
      client_->GetAction(FreshStartAt(per_node->id(), "x=4,y=0,battery=4", true)).ok());
  absl::StatusOr<v1::Session> again =
      Create("po1.pref", v1::MODE_MAX_PROBABILITY, true, false);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->plan_cache_hit());
  // Another width is another solution.
  absl::StatusOr<v1::Session> wider =
      Create("po1.pref", v1::MODE_MAX_PROBABILITY, true, false, 1e-4);
  ASSERT_TRUE(wider.ok()) << wider.status();
  EXPECT_FALSE(wider->plan_cache_hit());
}

// The server's solve budget (--max-solve-memory-mb): per-node probabilities multiply a
// solve's memory by the number of nodes; a session whose solve would exceed the budget
// is refused before its nodes are solved, naming the option that would make it fit,
// and the server goes on serving.
// A model on which double precision cannot certify 1e-10: 10,000 two-state cycles in
// a chain, each keeping 99.9% of its mass per sweep, above a fair lottery for g. The
// solver says so instead of sweeping for ever, and the service names the option to
// change.
std::string ChainOfSlowCyclesJson(int cycles) {
  // States: 0 = g (absorbing), 1 = sink, 2 = the lottery, then the cycles' pairs.
  std::string json = R"({"propositions": ["g"], "initial": [)";
  absl::StrAppend(
      &json, 2 + 2 * (cycles - 1), R"(], "states": [)",
      R"({"labels": ["g"], "choices": [{"action": "stay", "transitions": [[0, 1]]}]},)",
      R"({"labels": [], "choices": [{"action": "stay", "transitions": [[1, 1]]}]},)",
      R"({"labels": [], "choices": [{"action": "bet", "transitions": [[0, 0.5], [1, 0.5]]}]})");
  int next = 2;
  for (int i = 0; i < cycles; ++i) {
    const int a = 3 + 2 * i;
    const int b = a + 1;
    absl::StrAppend(&json,
                    R"(,{"labels": [], "choices": [{"action": "go", "transitions": [[)",
                    b, ", 0.999], [", next, R"(, 0.001]]}]})");
    absl::StrAppend(&json,
                    R"(,{"labels": [], "choices": [{"action": "go", "transitions": [[)",
                    a, ", 0.999], [", next, R"(, 0.001]]}]})");
    next = a;
  }
  absl::StrAppend(&json, "]}");
  return json;
}

TEST_F(ProbabilitiesServiceTest, AnEpsilonDoublePrecisionCannotCertifyNamesTheOption) {
  v1::CreateSessionRequest request;
  request.mutable_model()->mutable_json()->set_inline_(ChainOfSlowCyclesJson(10'000));
  request.mutable_specification()->set_text("outcome G = F g\n");
  request.mutable_options()->set_improvement_probabilities(true);
  request.mutable_options()->set_probability_epsilon(1e-10);
  absl::StatusOr<v1::Session> refused = client_->CreateSession(request);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument)
      << refused.status();
  EXPECT_EQ(rpc::ReasonOf(refused.status()), "EPSILON_NOT_CERTIFIABLE")
      << refused.status();
  EXPECT_EQ(rpc::FieldOf(refused.status()), "options.probability_epsilon")
      << refused.status();
  EXPECT_THAT(std::string(refused.status().message()),
              ::testing::HasSubstr("double precision"));
}

TEST(SolveMemoryServiceTest, ASolveAboveTheBudgetIsRefusedNamingWhatTakesTheMemory) {
  const mdp::GridworldSpec world = WithBattery(24, 12, 6);
  auto model = std::make_shared<const mdp::Mdp>(mdp::BuildGridworld(world).value());
  planning::SolveOptions options;
  options.improvement_probabilities = true;
  options.node_probabilities = true;
  const planning::SolutionShape with =
      SolveFromEverywhere(model, AutomatonOf(ReadExample("po2.pref")).value(), options)
          .value()
          ->shape();
  planning::SolutionShape without = with;
  without.node_probabilities = false;
  // A budget in whole MiB between the two.
  const uint64_t budget_mb = planning::PeakSolveBytes(without) / (1 << 20) + 1;
  ASSERT_GT(planning::PeakSolveBytes(with), budget_mb << 20)
      << "a larger world is needed";

  const std::string dir = MakeTempDir("solve-memory");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server = ServerProcess::Start(
      dir, {"--store=memory", absl::StrCat("--max-solve-memory-mb=", budget_mb)});
  ASSERT_TRUE(server.ok()) << server.status();
  std::unique_ptr<client::Client> client = (*server)->Connect().value();
  v1::CreateSessionRequest request = RunningExampleRequest("po2.pref");
  request.mutable_model()->mutable_gridworld()->set_inline_(mdp::GridworldToText(world));
  request.mutable_options()->set_mode(v1::MODE_MAX_PROBABILITY);
  request.mutable_options()->set_node_probabilities(true);
  absl::StatusOr<v1::Session> refused = client->CreateSession(request);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(rpc::ReasonOf(refused.status()), "SOLVE_TOO_LARGE");
  EXPECT_EQ(rpc::FieldOf(refused.status()), "options.node_probabilities");
  EXPECT_THAT(refused.status().message(), ::testing::HasSubstr("fits without them"));
  EXPECT_THAT(refused.status().message(),
              ::testing::HasSubstr(absl::StrCat(budget_mb, ".0 MiB")));

  request.mutable_options()->set_node_probabilities(false);
  absl::StatusOr<v1::Session> solved = client->CreateSession(request);
  ASSERT_TRUE(solved.ok()) << solved.status();
  absl::StatusOr<v1::ActionResponse> d = client->GetAction(FreshStartAt(
      solved->id(), model->StateName(model->initial_states().front()), false));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_TRUE(d->decision().has_improvement_probability());
}

}  // namespace
}  // namespace opportune::testing
