// Integration tests of the real server binary on a loopback port: every RPC, the same
// answers as planning offline on the running example, the caches, resuming a dropped
// stream, tenants, uploads, health and draining.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/planning/executor.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "tests/server/server_process.h"
#include "tests/server/suite_server.h"
#include "tests/support/running_example.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;

constexpr char kAlpha[] = "alpha-token";
constexpr char kBeta[] = "beta-token";

class ServiceTest : public SuiteServerTest<ServiceTest> {
 protected:
  static void SetUpTestSuite() {
    const std::string& dir = MakeSuiteDir("service");
    std::ofstream(dir + "/tokens") << "# test tenants\n"
                                   << kAlpha << " alpha\n"
                                   << kBeta << " beta\n";
    StartServer({"--store=sqlite:" + dir + "/store.db", "--tokens=" + dir + "/tokens",
                 "--max-message-mb=4", "--max-batch-updates=16"});
  }
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(SuiteServerTest::SetUp());
    absl::StatusOr<std::unique_ptr<client::Client>> c = server().Connect(kAlpha);
    ASSERT_TRUE(c.ok()) << c.status();
    alpha_ = *std::move(c);
    c = server().Connect(kBeta);
    ASSERT_TRUE(c.ok()) << c.status();
    beta_ = *std::move(c);
  }

  v1::Session Create(const v1::CreateSessionRequest& request) {
    std::vector<v1::Progress> progress;
    absl::StatusOr<v1::Session> s = alpha_->CreateSession(
        request, [&](const v1::Progress& p) { progress.push_back(p); });
    EXPECT_TRUE(s.ok()) << s.status();
    EXPECT_FALSE(progress.empty());
    for (size_t i = 1; i < progress.size(); ++i) {
      EXPECT_GE(progress[i].fraction(), progress[i - 1].fraction());
    }
    return s.value_or(v1::Session());
  }

  // The server's open action streams once their handlers have ended, waiting at most
  // 5 s: a cancelled stream's handler may still be applying an update it had read.
  uint64_t OpenStreamsOnceClosed() {
    uint64_t open = 1;
    for (int i = 0; i < 100 && open != 0; ++i) {
      absl::StatusOr<v1::ServerStatus> status = alpha_->GetServerStatus();
      open = status.ok() ? status->open_streams() : 1;
      if (open != 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return open;
  }

  std::unique_ptr<client::Client> alpha_;
  std::unique_ptr<client::Client> beta_;
};

void ExpectSameDecision(const v1::Decision& got, const v1::Decision& want,
                        const std::string& where) {
  EXPECT_EQ(got.state(), want.state()) << where;
  EXPECT_EQ(got.rule(), want.rule()) << where;
  EXPECT_EQ(got.action(), want.action()) << where;
  EXPECT_THAT(got.actions(), ::testing::ElementsAreArray(want.actions())) << where;
  EXPECT_THAT(got.secured(), ::testing::ElementsAreArray(want.secured())) << where;
  EXPECT_EQ(got.aim(), want.aim()) << where;
  EXPECT_EQ(got.node(), want.node()) << where;
  EXPECT_EQ(got.improved(), want.improved()) << where;
  EXPECT_EQ(got.guaranteed(), want.guaranteed()) << where;
  EXPECT_EQ(got.possible(), want.possible()) << where;
  EXPECT_EQ(got.explanation(), want.explanation()) << where;
}

TEST_F(ServiceTest, AnswersLikeTheOfflinePlannerAtEveryStateInBothModes) {
  for (const std::string spec : {"po1.pref", "po2.pref"}) {
    const v1::Session session = Create(RunningExampleRequest(spec));
    ASSERT_FALSE(session.id().empty());
    const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan(spec);
    EXPECT_EQ(session.sizes().model_states(), plan->model().num_states());
    EXPECT_EQ(session.sizes().product_states(), plan->product().num_states());
    EXPECT_EQ(session.sizes().preference_nodes(), plan->regions().num_nodes());
    ASSERT_EQ(session.initial_size(), 1);
    EXPECT_EQ(session.initial(0).state(), "(x=2,y=1,battery=4)");
    for (planning::Mode mode :
         {planning::Mode::kAlmostSureOnly, planning::Mode::kAllowPositive}) {
      for (mdp::StateIndex s = 0; s < plan->model().num_states(); ++s) {
        planning::Executor executor(plan, mode);
        const planning::Decision want = executor.Start(s).value();
        v1::GetActionRequest request;
        request.set_session_id(session.id());
        request.set_state(plan->model().StateName(s));
        request.set_mode(mode == planning::Mode::kAllowPositive
                             ? v1::MODE_ALLOW_POSITIVE
                             : v1::MODE_ALMOST_SURE_ONLY);
        absl::StatusOr<v1::ActionResponse> got = alpha_->GetAction(request);
        ASSERT_TRUE(got.ok()) << got.status();
        ExpectSameDecision(got->decision(), server::DecisionToProto(*plan, want),
                           absl::StrCat(spec, " at ", plan->model().StateName(s)));
      }
    }
  }
}

TEST_F(ServiceTest, RobotRunsMatchTheLocalExecutorStepByStep) {
  const v1::Session session = Create(RunningExampleRequest("po2.pref"));
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  std::mt19937_64 rng(7);
  for (int episode = 0; episode < 20; ++episode) {
    const mdp::StateIndex start = m.initial_states().front();
    planning::Executor local(plan, planning::Mode::kAllowPositive);
    planning::Decision d = local.Start(start).value();
    v1::CreateRobotRequest create;
    create.set_session_id(session.id());
    create.set_robot_id(absl::StrCat("walker-", episode));
    create.set_state(m.StateName(start));
    create.set_mode(v1::MODE_ALLOW_POSITIVE);
    absl::StatusOr<v1::Robot> robot = alpha_->CreateRobot(create);
    ASSERT_TRUE(robot.ok()) << robot.status();
    ExpectSameDecision(robot->decision(), server::DecisionToProto(*plan, d), "start");
    mdp::StateIndex s = start;
    for (uint64_t seq = 1; seq <= 12; ++seq) {
      const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
      const size_t t =
          m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c));
      s = m.successor(t);
      d = local.Observe(s, m.action(c)).value();
      v1::GetActionRequest update;
      update.set_session_id(session.id());
      update.set_robot_id(create.robot_id());
      update.set_seq(seq);
      update.set_state(m.StateName(s));
      update.set_action(m.action(c));
      absl::StatusOr<v1::ActionResponse> got = alpha_->GetAction(update);
      ASSERT_TRUE(got.ok()) << got.status();
      EXPECT_EQ(got->seq(), seq);
      EXPECT_FALSE(got->replayed());
      ExpectSameDecision(got->decision(), server::DecisionToProto(*plan, d),
                         absl::StrCat("episode ", episode, " step ", seq));
      // The same update again is answered from the store, unchanged.
      absl::StatusOr<v1::ActionResponse> again = alpha_->GetAction(update);
      ASSERT_TRUE(again.ok()) << again.status();
      EXPECT_TRUE(again->replayed());
      EXPECT_EQ(again->decision().SerializeAsString(),
                got->decision().SerializeAsString());
    }
  }
}

TEST_F(ServiceTest, SecondSessionWithTheSameSpecificationHitsTheCaches) {
  const absl::StatusOr<v1::ServerStatus> before = alpha_->GetServerStatus();
  ASSERT_TRUE(before.ok()) << before.status();
  v1::CreateSessionRequest request = RunningExampleRequest("po1.pref");
  request.mutable_options()->add_starts("x=2,y=1,battery=4");
  const v1::Session first = Create(request);
  // The same preferences written differently: comments, order, spacing.
  const std::string text = ReadExample("po1.pref");
  request.mutable_specification()->set_text("# reworded\n" + text + "\n\n");
  const v1::Session second = Create(request);
  EXPECT_TRUE(second.automaton_cache_hit());
  EXPECT_TRUE(second.plan_cache_hit());
  EXPECT_EQ(second.specification_hash(), first.specification_hash());
  EXPECT_EQ(second.model_sha256(), first.model_sha256());
  EXPECT_NE(second.id(), first.id());
  const absl::StatusOr<v1::ServerStatus> after = alpha_->GetServerStatus();
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_GT(after->automaton_cache().hits(), before->automaton_cache().hits());
  EXPECT_GT(after->plan_cache().hits(), before->plan_cache().hits());
  absl::StatusOr<std::string> metrics = server().ScrapeMetrics();
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_THAT(*metrics, HasSubstr("opportune_automaton_cache_hits"));
  EXPECT_THAT(
      *metrics,
      HasSubstr("opportune_requests_total{method=\"CreateSession\",code=\"OK\"}"));
  EXPECT_THAT(*metrics,
              HasSubstr("opportune_request_seconds_bucket{method=\"GetServerStatus\""));
  EXPECT_THAT(*metrics, HasSubstr(absl::StrCat("opportune_plan_cache_hits ",
                                               after->plan_cache().hits())));
}

TEST_F(ServiceTest, DroppedStreamResumesWithoutRepeatingOrSkipping) {
  const v1::Session session = Create(RunningExampleRequest("po1.pref"));
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po1.pref");
  const mdp::Mdp& m = plan->model();
  // The robot's trajectory, decided by a local executor: 30 observations.
  planning::Executor local(plan, planning::Mode::kAlmostSureOnly);
  planning::Decision d = local.Start(m.initial_states().front()).value();
  std::vector<v1::RobotUpdate> updates;
  std::vector<v1::Decision> expected;
  std::mt19937_64 rng(3);
  for (uint64_t seq = 1; seq <= 30; ++seq) {
    const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
    const size_t t =
        m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c));
    d = local.Observe(m.successor(t), m.action(c)).value();
    v1::RobotUpdate u;
    u.set_session_id(session.id());
    u.set_robot_id("resumer");
    u.set_seq(seq);
    u.set_state(m.StateName(m.successor(t)));
    u.set_action(m.action(c));
    updates.push_back(u);
    expected.push_back(server::DecisionToProto(*plan, d));
  }
  v1::CreateRobotRequest create;
  create.set_session_id(session.id());
  create.set_robot_id("resumer");
  create.set_state(m.StateName(m.initial_states().front()));
  ASSERT_TRUE(alpha_->CreateRobot(create).ok());

  // First stream: send 12 updates, read only 5 answers, then drop the connection.
  {
    std::unique_ptr<client::ActionStream> stream = alpha_->OpenActionStream(session.id());
    for (int i = 0; i < 12; ++i) ASSERT_TRUE(stream->Send(updates[size_t(i)]));
    for (int i = 0; i < 5; ++i) {
      v1::StreamActionsResponse r;
      ASSERT_TRUE(stream->Read(r));
      ASSERT_TRUE(r.has_action()) << r.error().message();
      EXPECT_EQ(r.seq(), uint64_t(i + 1));
      ExpectSameDecision(r.action().decision(), expected[size_t(i)], "first stream");
    }
    stream->Cancel();
    EXPECT_FALSE(stream->Finish().ok());
  }
  // Until its handler ends, the dropped stream may still apply an update it had read:
  // then the resent update below would be stale instead of replayed.
  ASSERT_EQ(OpenStreamsOnceClosed(), 0u) << "the dropped stream's handler did not end";
  // Resume: the robot tells how far the server got; send from there on.
  absl::StatusOr<v1::Robot> robot = alpha_->GetRobot(session.id(), "resumer");
  ASSERT_TRUE(robot.ok()) << robot.status();
  const uint64_t applied = robot->seq();
  EXPECT_GE(applied, 5u);
  EXPECT_LE(applied, 12u);
  ExpectSameDecision(robot->decision(), expected[applied - 1], "after the drop");
  std::unique_ptr<client::ActionStream> stream = alpha_->OpenActionStream(session.id());
  // A resent last update is replayed; an older one is refused as stale.
  ASSERT_TRUE(stream->Send(updates[applied - 1]));
  if (applied >= 2) {
    ASSERT_TRUE(stream->Send(updates[applied - 2]));
  }
  for (size_t i = applied; i < updates.size(); ++i) {
    ASSERT_TRUE(stream->Send(updates[i]));
  }
  v1::StreamActionsResponse r;
  ASSERT_TRUE(stream->Read(r));
  ASSERT_TRUE(r.has_action());
  EXPECT_TRUE(r.action().replayed());
  if (applied >= 2) {
    ASSERT_TRUE(stream->Read(r));
    ASSERT_TRUE(r.has_error());
    EXPECT_EQ(r.error().code(), int(absl::StatusCode::kFailedPrecondition));
    EXPECT_EQ(rpc::ReasonOf(rpc::FromRpcStatus(r.error())), "STALE_SEQUENCE");
  }
  for (size_t i = applied; i < updates.size(); ++i) {
    ASSERT_TRUE(stream->Read(r));
    ASSERT_TRUE(r.has_action()) << r.error().message();
    EXPECT_EQ(r.seq(), i + 1);
    EXPECT_FALSE(r.action().replayed());
    ExpectSameDecision(r.action().decision(), expected[i],
                       absl::StrCat("resumed ", i + 1));
  }
  // The server counts the open stream (the cancelled one may still be closing).
  EXPECT_GE(alpha_->GetServerStatus()->open_streams(), 1u);
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ(alpha_->GetRobot(session.id(), "resumer")->seq(), 30u);
  EXPECT_EQ(OpenStreamsOnceClosed(), 0u);
}

TEST_F(ServiceTest, BatchedUpdatesAnswerLikeSingleOnesInOrder) {
  const v1::Session session = Create(RunningExampleRequest("po2.pref"));
  const std::shared_ptr<const planning::Plan> plan = RunningExamplePlan("po2.pref");
  const mdp::Mdp& m = plan->model();
  struct Walker {
    std::string id;
    planning::Executor local;
    planning::Decision d;
    uint64_t seq = 0;
  };
  std::vector<Walker> fleet;
  for (int i = 0; i < 6; ++i) {
    planning::Executor local(plan, i % 2 == 0 ? planning::Mode::kAllowPositive
                                              : planning::Mode::kAlmostSureOnly);
    const mdp::StateIndex start = m.initial_states().front();
    planning::Decision d = local.Start(start).value();
    v1::CreateRobotRequest create;
    create.set_session_id(session.id());
    create.set_robot_id(absl::StrCat("batch-", i));
    create.set_state(m.StateName(start));
    create.set_mode(i % 2 == 0 ? v1::MODE_ALLOW_POSITIVE : v1::MODE_ALMOST_SURE_ONLY);
    ASSERT_TRUE(alpha_->CreateRobot(create).ok());
    fleet.push_back({create.robot_id(), std::move(local), std::move(d), 0});
  }
  std::mt19937_64 rng(11);
  // The next update of a walker (its local executor steps along), and its answer.
  auto step = [&](Walker& w, v1::RobotUpdateBatch& batch,
                  std::vector<std::optional<v1::Decision>>& expected) {
    const mdp::ChoiceIndex c = w.d.choices[rng() % w.d.choices.size()];
    const size_t t =
        m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c));
    w.d = w.local.Observe(m.successor(t), m.action(c)).value();
    v1::RobotUpdate* u = batch.add_updates();
    u->set_session_id(session.id());
    u->set_robot_id(w.id);
    u->set_seq(++w.seq);
    u->set_state(m.StateName(m.successor(t)));
    u->set_action(m.action(c));
    expected.push_back(server::DecisionToProto(*plan, w.d));
  };
  std::unique_ptr<client::ActionBatchStream> stream =
      alpha_->OpenActionBatchStream(session.id());
  for (int tick = 0; tick < 10; ++tick) {
    v1::RobotUpdateBatch batch;
    std::vector<std::optional<v1::Decision>> expected;
    for (size_t i = 0; i < fleet.size(); ++i) {
      if (i == 2) {  // a failing update in the middle gets its error; the rest apply
        v1::RobotUpdate* bad = batch.add_updates();
        bad->set_session_id(session.id());
        bad->set_robot_id("no-such-robot");
        bad->set_seq(1);
        bad->set_state(m.StateName(m.initial_states().front()));
        expected.push_back(std::nullopt);
      }
      step(fleet[i], batch, expected);
    }
    step(fleet[size_t(tick) % fleet.size()], batch, expected);  // twice in one batch
    ASSERT_TRUE(stream->Send(batch));
    v1::ActionBatch answer;
    ASSERT_TRUE(stream->Read(answer));
    EXPECT_FALSE(answer.has_error());
    ASSERT_EQ(answer.results_size(), batch.updates_size());
    for (int i = 0; i < answer.results_size(); ++i) {
      const v1::StreamActionsResponse& r = answer.results(i);
      const std::string where = absl::StrCat("tick ", tick, " update ", i);
      EXPECT_EQ(r.robot_id(), batch.updates(i).robot_id()) << where;
      EXPECT_EQ(r.seq(), batch.updates(i).seq()) << where;
      if (!expected[size_t(i)].has_value()) {
        ASSERT_TRUE(r.has_error()) << where;
        EXPECT_EQ(r.error().code(), int(absl::StatusCode::kNotFound)) << where;
        EXPECT_EQ(rpc::ReasonOf(rpc::FromRpcStatus(r.error())), "ROBOT_NOT_FOUND");
        continue;
      }
      ASSERT_TRUE(r.has_action()) << where << ": " << r.error().message();
      ExpectSameDecision(r.action().decision(), *expected[size_t(i)], where);
    }
  }
  // More updates than --max-batch-updates (16): refused whole, nothing applied, and
  // the stream goes on.
  v1::RobotUpdateBatch big;
  std::vector<std::optional<v1::Decision>> ignored;
  std::vector<uint64_t> seq_before;
  for (const Walker& w : fleet) seq_before.push_back(w.seq);
  for (int i = 0; i < 3; ++i) {
    for (Walker& w : fleet) step(w, big, ignored);
  }
  ASSERT_GT(big.updates_size(), 16);
  ASSERT_TRUE(stream->Send(big));
  v1::ActionBatch refused;
  ASSERT_TRUE(stream->Read(refused));
  ASSERT_TRUE(refused.has_error());
  EXPECT_EQ(refused.error().code(), int(absl::StatusCode::kResourceExhausted));
  EXPECT_EQ(rpc::ReasonOf(rpc::FromRpcStatus(refused.error())), "BATCH_TOO_LARGE");
  EXPECT_EQ(refused.results_size(), 0);
  for (size_t i = 0; i < fleet.size(); ++i) {
    EXPECT_EQ(alpha_->GetRobot(session.id(), fleet[i].id)->seq(), seq_before[i]);
  }
  ASSERT_TRUE(stream->Send(v1::RobotUpdateBatch()));  // empty: an empty answer
  v1::ActionBatch empty;
  ASSERT_TRUE(stream->Read(empty));
  EXPECT_FALSE(empty.has_error());
  EXPECT_EQ(empty.results_size(), 0);
  EXPECT_TRUE(stream->Finish().ok());
  // Another tenant's batch cannot touch these robots.
  std::unique_ptr<client::ActionBatchStream> foreign =
      beta_->OpenActionBatchStream(session.id());
  v1::RobotUpdateBatch theirs;
  *theirs.add_updates() = big.updates(0);
  ASSERT_TRUE(foreign->Send(theirs));
  v1::ActionBatch denied;
  ASSERT_TRUE(foreign->Read(denied));
  ASSERT_EQ(denied.results_size(), 1);
  EXPECT_EQ(denied.results(0).error().code(), int(absl::StatusCode::kNotFound));
  EXPECT_TRUE(foreign->Finish().ok());
}

TEST_F(ServiceTest, TenantsSeeOnlyTheirOwnSessions) {
  const v1::Session session = Create(RunningExampleRequest("po1.pref"));
  EXPECT_EQ(beta_->GetSession(session.id()).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(beta_->DeleteSession(session.id()).code(), absl::StatusCode::kNotFound);
  v1::GetActionRequest act;
  act.set_session_id(session.id());
  act.set_state("x=2,y=1,battery=4");
  EXPECT_EQ(beta_->GetAction(act).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(beta_->ListRobots(session.id()).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(beta_->ExportAutomaton(session.id(), v1::EXPORT_FORMAT_DOT).status().code(),
            absl::StatusCode::kNotFound);
  const absl::StatusOr<std::vector<v1::Session>> theirs = beta_->ListSessions();
  ASSERT_TRUE(theirs.ok()) << theirs.status();
  for (const v1::Session& s : *theirs) EXPECT_EQ(s.tenant(), "beta");
  const absl::StatusOr<std::vector<v1::Session>> mine = alpha_->ListSessions();
  ASSERT_TRUE(mine.ok()) << mine.status();
  bool listed = false;
  for (const v1::Session& s : *mine) {
    EXPECT_EQ(s.tenant(), "alpha");
    listed = listed || s.id() == session.id();
  }
  EXPECT_TRUE(listed);
  EXPECT_TRUE(alpha_->GetAction(act).ok());  // still there for its owner
}

TEST_F(ServiceTest, LargeModelsTravelAsDeduplicatedChunkedUploads) {
  // A 60x60 gridworld with a battery: its JSON is far above gRPC's 4 MiB default.
  mdp::GridworldSpec grid;
  grid.width = grid.height = 60;
  grid.battery_capacity = 6;
  grid.regions = {{"a", {{59, 0}}},  {"b", {{1, 2}}},  {"e", {{0, 0}}},
                  {"c", {{30, 30}}}, {"d", {{3, 50}}}, {"f", {{40, 3}}}};
  grid.starts = {mdp::GridStart{{2, 1}, -1}};
  const mdp::Mdp model = mdp::BuildGridworld(grid).value();
  const std::string json = mdp::MdpToJson(model);
  ASSERT_GT(json.size(), size_t{4} << 20);
  absl::StatusOr<v1::Blob> blob = alpha_->Upload(json, 256 << 10);
  ASSERT_TRUE(blob.ok()) << blob.status();
  EXPECT_FALSE(blob->deduplicated());
  EXPECT_EQ(blob->size(), json.size());
  absl::StatusOr<v1::Blob> again = alpha_->Upload(json, 256 << 10);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->deduplicated());
  EXPECT_EQ(again->sha256(), blob->sha256());

  v1::CreateSessionRequest request;
  request.mutable_model()->mutable_json()->set_blob_sha256(blob->sha256());
  request.mutable_specification()->set_text(ReadExample("po1.pref"));
  request.mutable_options()->set_plan_from_initial_states(true);
  const v1::Session session = Create(request);
  EXPECT_EQ(session.sizes().model_states(), model.num_states());
  EXPECT_EQ(session.sizes().model_transitions(), model.num_transitions());
  // Inline, the same model is too large for one message.
  v1::CreateSessionRequest inline_request = request;
  inline_request.mutable_model()->mutable_json()->set_inline_(json);
  const absl::Status s = alpha_->CreateSession(inline_request).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
}

TEST_F(ServiceTest, ExportsComparisonsAndValidation) {
  const v1::Session session = Create(RunningExampleRequest("po1.pref"));
  absl::StatusOr<v1::ExportAutomatonResponse> e =
      alpha_->ExportAutomaton(session.id(), v1::EXPORT_FORMAT_DOT);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_THAT(e->content(), HasSubstr("digraph"));
  e = alpha_->ExportAutomaton(session.id(), v1::EXPORT_FORMAT_GRAPH);
  ASSERT_TRUE(e.ok());
  EXPECT_THAT(e->content(), HasSubstr("{B, E}"));
  e = alpha_->ExportAutomaton(session.id(), v1::EXPORT_FORMAT_JSON);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->media_type(), "application/json");
  EXPECT_FALSE(nlohmann::json::parse(e->content(), nullptr, false).is_discarded());
  e = alpha_->ExportAutomaton(session.id(), v1::EXPORT_FORMAT_HOA);
  ASSERT_TRUE(e.ok());
  size_t automata = 0;
  for (size_t p = e->content().find("HOA: v1"); p != std::string::npos;
       p = e->content().find("HOA: v1", p + 1)) {
    ++automata;
  }
  EXPECT_EQ(automata, 3u);  // A, B, E

  struct Case {
    std::vector<std::string> a, b;
    v1::Verdict verdict;
  };
  for (const Case& c : std::vector<Case>{{{"B"}, {"A"}, v1::VERDICT_BETTER},
                                         {{"A"}, {"E"}, v1::VERDICT_WORSE},
                                         {{"B"}, {"E"}, v1::VERDICT_INCOMPARABLE},
                                         {{"A", "B"}, {"B"}, v1::VERDICT_INDIFFERENT},
                                         {{}, {"A"}, v1::VERDICT_WORSE}}) {
    v1::CompareOutcomesRequest request;
    request.set_session_id(session.id());
    for (const std::string& x : c.a) request.add_a(x);
    for (const std::string& x : c.b) request.add_b(x);
    absl::StatusOr<v1::CompareOutcomesResponse> r = alpha_->CompareOutcomes(request);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->verdict(), c.verdict)
        << ::testing::PrintToString(c.a) << " vs " << ::testing::PrintToString(c.b);
  }

  v1::Specification spec;
  spec.set_text(ReadExample("po2.pref"));
  absl::StatusOr<v1::ValidateSpecificationResponse> v =
      alpha_->ValidateSpecification(spec);
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_TRUE(v->valid());
  EXPECT_FALSE(v->outcomes().empty());
  EXPECT_FALSE(v->nodes().empty());
  EXPECT_EQ(v->specification_hash().size(), 32u);
  spec.set_text("outcome A = F a\noutcome B = F (b &)\nB > A\n");
  spec.set_name("broken.pref");
  v = alpha_->ValidateSpecification(spec);
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_FALSE(v->valid());
  EXPECT_EQ(v->line(), 2);
  EXPECT_GT(v->column(), 1);
  EXPECT_THAT(v->error(), HasSubstr("broken.pref:2:"));
}

TEST_F(ServiceTest, RobotsAndSessionsAreListedAndDeleted) {
  const v1::Session session = Create(RunningExampleRequest("po1.pref"));
  for (const char* id : {"r2", "r1", "r3"}) {
    v1::CreateRobotRequest create;
    create.set_session_id(session.id());
    create.set_robot_id(id);
    create.set_state("x=2,y=1,battery=4");
    ASSERT_TRUE(alpha_->CreateRobot(create).ok());
  }
  v1::CreateRobotRequest anonymous;
  anonymous.set_session_id(session.id());
  anonymous.set_state("0,0,1");
  absl::StatusOr<v1::Robot> named = alpha_->CreateRobot(anonymous);
  ASSERT_TRUE(named.ok()) << named.status();
  EXPECT_THAT(named->robot_id(), ::testing::StartsWith("robot-"));
  absl::StatusOr<std::vector<v1::Robot>> robots = alpha_->ListRobots(session.id());
  ASSERT_TRUE(robots.ok());
  ASSERT_EQ(robots->size(), 4u);
  EXPECT_EQ((*robots)[0].robot_id(), "r1");
  EXPECT_EQ(alpha_->GetSession(session.id())->robots(), 4);
  ASSERT_TRUE(alpha_->DeleteRobot(session.id(), "r2").ok());
  EXPECT_EQ(alpha_->GetRobot(session.id(), "r2").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(alpha_->ListRobots(session.id())->size(), 3u);
  ASSERT_TRUE(alpha_->DeleteSession(session.id()).ok());
  EXPECT_EQ(alpha_->GetSession(session.id()).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(alpha_->GetRobot(session.id(), "r1").status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(ServiceTest, ResyncAcceptsAMovedRobot) {
  const v1::Session session = Create(RunningExampleRequest("po1.pref"));
  v1::CreateRobotRequest create;
  create.set_session_id(session.id());
  create.set_robot_id("carried");
  create.set_state("x=2,y=1,battery=4");
  ASSERT_TRUE(alpha_->CreateRobot(create).ok());
  v1::GetActionRequest update;
  update.set_session_id(session.id());
  update.set_robot_id("carried");
  update.set_seq(1);
  update.set_state("x=4,y=4,battery=4");  // two cells away: impossible by the model
  absl::Status s = alpha_->GetAction(update).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(rpc::ReasonOf(s), "IMPOSSIBLE_OBSERVATION");
  update.set_resync(true);
  absl::StatusOr<v1::ActionResponse> r = alpha_->GetAction(update);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->decision().state(), "(x=4,y=4,battery=4)");
  EXPECT_EQ(r->seq(), 1u);
}

// The running example's session with one robot at its start.
absl::StatusOr<v1::Session> SessionWithRobot(client::Client& c,
                                             const std::string& robot) {
  absl::StatusOr<v1::Session> session = c.CreateSession(RunningExampleRequest());
  if (!session.ok()) return session.status();
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id(robot);
  create.set_state("x=2,y=1,battery=4");
  if (absl::StatusOr<v1::Robot> r = c.CreateRobot(create); !r.ok()) return r.status();
  return session;
}

TEST(ServiceDrainTest, SigtermTurnsHealthNotServingAndStopsTheStreams) {
  const std::string dir = MakeTempDir("drain");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--drain-seconds=2"});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::unique_ptr<client::Client>> c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  auto health = grpc::health::v1::Health::NewStub((*c)->channel());
  {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  absl::StatusOr<v1::Session> session = SessionWithRobot(**c, "r");
  ASSERT_TRUE(session.ok()) << session.status();
  std::unique_ptr<client::ActionStream> stream = (*c)->OpenActionStream(session->id());
  v1::RobotUpdate update;
  update.set_session_id(session->id());
  update.set_robot_id("r");
  update.set_seq(1);
  update.set_state("x=1,y=1,battery=3");
  ASSERT_TRUE(stream->Send(update));
  v1::StreamActionsResponse response;
  ASSERT_TRUE(stream->Read(response));
  ASSERT_TRUE(response.has_action());

  (*server)->Signal(SIGTERM);
  // The open stream ends within the drain deadline, whatever the client does.
  update.set_seq(2);
  update.set_state("x=0,y=1,battery=2");
  stream->Send(update);
  const absl::Status end = stream->Finish();
  EXPECT_TRUE(end.code() == absl::StatusCode::kUnavailable ||
              end.code() == absl::StatusCode::kCancelled || end.ok())
      << end;
  absl::StatusOr<int> exit = (*server)->Wait(15000);
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, 0);
  // New calls after the drain are refused.
  EXPECT_EQ((*c)->GetServerStatus().status().code(), absl::StatusCode::kUnavailable);
}

TEST(ServiceStoreTest, AStoreFileDeletedUnderTheServerRefusesWritesAndHealthSaysSo) {
  const std::string dir = MakeTempDir("deleted-store");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=sqlite:" + dir + "/store.db"});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::unique_ptr<client::Client>> c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  absl::StatusOr<v1::Session> session = SessionWithRobot(**c, "r");
  ASSERT_TRUE(session.ok()) << session.status();
  ASSERT_EQ(unlink((dir + "/store.db").c_str()), 0);
  // Every write is refused as a retry-later, never acknowledged into a deleted file.
  v1::GetActionRequest update;
  update.set_session_id(session->id());
  update.set_robot_id("r");
  update.set_seq(1);
  update.set_state("x=1,y=1,battery=3");
  for (const absl::Status& s : {(*c)->GetAction(update).status(),
                                (*c)->CreateSession(RunningExampleRequest()).status()}) {
    EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
    EXPECT_EQ(rpc::ReasonOf(s), "STORE_UNAVAILABLE") << s;
  }
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("q");
  create.set_state("x=2,y=1,battery=4");
  EXPECT_EQ((*c)->CreateRobot(create).status().code(), absl::StatusCode::kUnavailable);
  // And health turns NOT_SERVING (the store is checked every second).
  auto health = grpc::health::v1::Health::NewStub((*c)->channel());
  grpc::health::v1::HealthCheckResponse::ServingStatus seen =
      grpc::health::v1::HealthCheckResponse::SERVING;
  for (int i = 0; i < 100 && seen == grpc::health::v1::HealthCheckResponse::SERVING;
       ++i) {
    grpc::ClientContext context;
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    if (health->Check(&context, request, &response).ok()) seen = response.status();
    absl::SleepFor(absl::Milliseconds(100));
  }
  EXPECT_EQ(seen, grpc::health::v1::HealthCheckResponse::NOT_SERVING);
}

}  // namespace
}  // namespace opportune::testing
