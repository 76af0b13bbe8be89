// Several clients at once: sessions created concurrently (sharing automata, identical
// ones solved once), robots walked by unary calls and by streams, racing duplicates of
// the same update, lists, status and deletes, all against one server. Every answer is
// checked against a local executor; racing writers never both apply an update. Run under
// ASan in `make test` (the server binary of that build is instrumented too).
#include <atomic>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"
#include "tests/server/server_process.h"
#include "tests/support/running_example.h"

namespace opportune::testing {
namespace {

TEST(ConcurrencyTest, ClientsSessionsAndStreamsAtOnce) {
  const std::string dir = MakeTempDir("concurrency");
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=sqlite:" + dir + "/store.db"});
  ASSERT_TRUE(server.ok()) << server.status();
  const std::vector<std::string> specs = {"po1.pref", "po2.pref"};
  std::vector<std::shared_ptr<const planning::Plan>> plans;
  for (const std::string& s : specs) plans.push_back(RunningExamplePlan(s));

  constexpr int kClients = 6;
  std::atomic<int> failures{0};
  std::atomic<int> updates{0};
  auto fail = [&](const std::string& what) {
    ++failures;
    ADD_FAILURE() << what;
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < kClients; ++t) {
    threads.emplace_back([&, t] {
      auto client = (*server)->Connect().value();
      const int which = t % 2;
      const planning::Plan& plan = *plans[size_t(which)];
      const mdp::Mdp& m = plan.model();
      absl::StatusOr<v1::Session> session =
          client->CreateSession(RunningExampleRequest(specs[size_t(which)]));
      if (!session.ok())
        return fail(absl::StrCat("create: ", session.status().ToString()));
      std::mt19937_64 rng{static_cast<uint64_t>(t)};
      const bool use_stream = t >= 2;
      std::unique_ptr<client::ActionStream> stream;
      if (use_stream) stream = client->OpenActionStream(session->id());
      for (int robot = 0; robot < 3; ++robot) {
        const std::string id = absl::StrCat("c", t, "-r", robot);
        const mdp::StateIndex start = mdp::StateIndex(rng() % m.num_states());
        planning::Executor local(plans[size_t(which)], planning::Mode::kAlmostSureOnly);
        planning::Decision d = local.Start(start).value();
        v1::CreateRobotRequest create;
        create.set_session_id(session->id());
        create.set_robot_id(id);
        create.set_state(m.StateName(start));
        if (!client->CreateRobot(create).ok()) return fail("create robot " + id);
        for (uint64_t seq = 1; seq <= 25; ++seq) {
          const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
          const mdp::StateIndex next =
              m.successor(m.transition_begin(c) +
                          rng() % (m.transition_end(c) - m.transition_begin(c)));
          d = local.Observe(next, m.action(c)).value();
          const v1::Decision want = server::DecisionToProto(plan, d);
          v1::Decision got;
          if (use_stream) {
            v1::RobotUpdate u;
            u.set_session_id(session->id());
            u.set_robot_id(id);
            u.set_seq(seq);
            u.set_state(m.StateName(next));
            u.set_action(m.action(c));
            v1::StreamActionsResponse r;
            if (!stream->Send(u) || !stream->Read(r) || !r.has_action()) {
              return fail(
                  absl::StrCat(id, " stream seq ", seq, ": ", r.error().message()));
            }
            got = r.action().decision();
          } else {
            v1::GetActionRequest u;
            u.set_session_id(session->id());
            u.set_robot_id(id);
            u.set_seq(seq);
            u.set_state(m.StateName(next));
            u.set_action(m.action(c));
            absl::StatusOr<v1::ActionResponse> r = client->GetAction(u);
            if (!r.ok())
              return fail(absl::StrCat(id, " seq ", seq, ": ", r.status().ToString()));
            got = r->decision();
          }
          ++updates;
          if (got.state() != want.state() || got.rule() != want.rule() ||
              got.action() != want.action() || got.aim() != want.aim()) {
            return fail(absl::StrCat(id, " seq ", seq, ": got ", got.ShortDebugString(),
                                     " want ", want.ShortDebugString()));
          }
          if (seq % 10 == 0 && !client->ListSessions().ok()) return fail("list");
          if (seq % 7 == 0 && !client->GetServerStatus().ok()) return fail("status");
        }
      }
      if (use_stream && !stream->Finish().ok()) return fail("stream finish");
      if (t == 0 && !client->DeleteSession(session->id()).ok()) return fail("delete");
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(updates.load(), kClients * 3 * 25);
  // Six creations of two distinct sessions at once: solved once each, however they
  // interleaved (the others waited for the running solve or found it cached).
  absl::StatusOr<std::string> metrics = (*server)->ScrapeMetrics();
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_NE(metrics->find("opportune_solve_seconds_count 2\n"), std::string::npos)
      << *metrics;
  EXPECT_NE(metrics->find("opportune_solves_from_cache_total 4\n"), std::string::npos);

  // Racing duplicates: four clients send the same updates of one robot at once.
  auto client = (*server)->Connect().value();
  absl::StatusOr<v1::Session> session = client->CreateSession(RunningExampleRequest());
  ASSERT_TRUE(session.ok());
  v1::CreateRobotRequest create;
  create.set_session_id(session->id());
  create.set_robot_id("contested");
  create.set_state("x=2,y=1,battery=4");
  ASSERT_TRUE(client->CreateRobot(create).ok());
  const std::vector<std::string> path = {"x=1,y=1,battery=3", "x=0,y=1,battery=2",
                                         "x=0,y=0,battery=1"};
  std::atomic<int> applied{0}, replayed{0}, refused{0};
  std::vector<std::thread> racers;
  for (int t = 0; t < 4; ++t) {
    racers.emplace_back([&] {
      auto c = (*server)->Connect().value();
      for (size_t i = 0; i < path.size(); ++i) {
        v1::GetActionRequest u;
        u.set_session_id(session->id());
        u.set_robot_id("contested");
        u.set_seq(i + 1);
        u.set_state(path[i]);
        // Retry until this seq is in (a racer may be a step behind the others).
        for (int attempt = 0; attempt < 200; ++attempt) {
          absl::StatusOr<v1::ActionResponse> r = c->GetAction(u);
          if (r.ok()) {
            ++(r->replayed() ? replayed : applied);
            break;
          }
          ++refused;
          if (rpc::ReasonOf(r.status()) == "STALE_SEQUENCE") break;  // others are ahead
          if (rpc::ReasonOf(r.status()) != "SKIPPED_SEQUENCE") {     // we are ahead: wait
            ADD_FAILURE() << r.status();
            break;
          }
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
      }
    });
  }
  for (std::thread& th : racers) th.join();
  EXPECT_EQ(applied.load(), 3);  // each update applied exactly once
  EXPECT_EQ(client->GetRobot(session->id(), "contested")->seq(), 3u);
  EXPECT_EQ(client->GetRobot(session->id(), "contested")->decision().state(),
            "(x=0,y=0,battery=1)");
}

}  // namespace
}  // namespace opportune::testing
