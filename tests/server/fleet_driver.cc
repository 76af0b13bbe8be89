#include "tests/server/fleet_driver.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/planning/executor.h"
#include "gtest/gtest.h"
#include "server/decision_proto.h"

namespace opportune::testing {

FleetRun PlanFleetRun(const std::shared_ptr<const planning::Plan>& plan,
                      const std::string& session, int robots, uint64_t steps,
                      uint64_t seed) {
  const mdp::Mdp& m = plan->model();
  std::mt19937_64 rng(seed);
  FleetRun run{session, {}};
  for (int r = 0; r < robots; ++r) {
    FleetRobot robot;
    robot.id = absl::StrCat("robot-", r);
    const mdp::StateIndex start = mdp::StateIndex(rng() % m.num_states());
    robot.start = m.StateName(start);
    planning::Executor local(plan, planning::Mode::kAlmostSureOnly);
    planning::Decision d = local.Start(start).value();
    for (uint64_t seq = 1; seq <= steps; ++seq) {
      const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
      const mdp::StateIndex next = m.successor(
          m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c)));
      d = local.Observe(next, m.action(c)).value();
      v1::RobotUpdate u;
      u.set_session_id(session);
      u.set_robot_id(robot.id);
      u.set_seq(seq);
      u.set_state(m.StateName(next));
      u.set_action(m.action(c));
      robot.updates.push_back(u);
      robot.expected.push_back(server::DecisionToProto(*plan, d));
    }
    run.robots.push_back(std::move(robot));
  }
  return run;
}

absl::Status CreateFleetRobots(client::Client& client, const FleetRun& run) {
  for (const FleetRobot& robot : run.robots) {
    v1::CreateRobotRequest create;
    create.set_session_id(run.session);
    create.set_robot_id(robot.id);
    create.set_state(robot.start);
    if (absl::StatusOr<v1::Robot> r = client.CreateRobot(create); !r.ok()) {
      return r.status();
    }
  }
  return absl::OkStatus();
}

FleetOutcome DriveFleet(const client::ClientOptions& options,
                        const std::vector<FleetRun>& runs, int under_way_after,
                        const std::function<void()>& under_way,
                        std::chrono::milliseconds round_pause) {
  std::atomic<int> errors{0}, mismatches{0}, acknowledged{0}, running{0};
  // Set once `under_way` has returned. Until then a run that has seen
  // `under_way_after` acknowledgements holds its stream open without sending, so what
  // `under_way` does (kill the replica serving the streams) meets open streams however
  // long it takes, instead of a fleet that finished meanwhile.
  std::atomic<bool> released{false};
  auto hold = [&] {
    while (!released.load() && acknowledged.load() >= under_way_after) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  };
  std::mutex failures_mu;
  FleetOutcome outcome;
  std::vector<std::thread> fleet;
  running = static_cast<int>(runs.size());
  for (const FleetRun& run : runs) {
    fleet.emplace_back([&, &run = run] {
      auto fail = [&](std::string why) {
        std::lock_guard<std::mutex> lock(failures_mu);
        outcome.failures.push_back(std::move(why));
      };
      absl::StatusOr<std::unique_ptr<client::Client>> c =
          client::Client::Connect(options);
      if (!c.ok()) {
        fail(absl::StrCat("connect: ", c.status().ToString()));
        --running;
        return;
      }
      const uint64_t steps = run.robots.front().updates.size();
      std::vector<uint64_t> next(run.robots.size(), 1);
      // Where the server is: at the start (a fleet may resume a run) and after a broken
      // stream. Waits at most 30 s per robot for a replica to answer.
      auto resume = [&]() -> bool {
        for (size_t r = 0; r < run.robots.size(); ++r) {
          absl::StatusOr<v1::Robot> robot = (*c)->GetRobot(run.session, run.robots[r].id);
          for (int attempt = 0; !robot.ok() && attempt < 300; ++attempt) {
            ++errors;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            robot = (*c)->GetRobot(run.session, run.robots[r].id);
          }
          if (!robot.ok()) {  // no replica answers: fail instead of waiting forever
            fail(absl::StrCat("no replica answers for ", run.robots[r].id, ": ",
                              robot.status().ToString()));
            return false;
          }
          next[r] = robot->seq() + 1;
        }
        return true;
      };
      if (!resume()) {
        --running;
        return;
      }
      std::unique_ptr<client::ActionStream> stream = (*c)->OpenActionStream(run.session);
      for (int guard = 0; guard < 2000; ++guard) {
        hold();
        bool done = true;
        for (uint64_t n : next) done = done && n > steps;
        if (done) break;
        bool broken = false;
        bool resync = false;  // an update was refused: ask where the server is
        for (size_t r = 0; r < run.robots.size() && !broken; ++r) {
          if (next[r] <= steps)
            broken = !stream->Send(run.robots[r].updates[next[r] - 1]);
        }
        for (size_t r = 0; r < run.robots.size() && !broken; ++r) {
          if (next[r] > steps) continue;
          v1::StreamActionsResponse resp;
          if (!stream->Read(resp)) {
            broken = true;
            break;
          }
          if (resp.has_error()) {
            ++errors;  // e.g. the replica went down between read and write
            resync = true;
            continue;
          }
          const v1::Decision& want = run.robots[r].expected[next[r] - 1];
          if (resp.action().decision().state() != want.state() ||
              resp.action().decision().action() != want.action() ||
              resp.action().decision().rule() != want.rule()) {
            ++mismatches;
          }
          ++next[r];
          ++acknowledged;
        }
        if (!broken) {
          if (round_pause.count() > 0) std::this_thread::sleep_for(round_pause);
          if (resync && !resume()) {
            stream->Cancel();
            stream->Finish().IgnoreError();
            --running;
            return;
          }
          continue;
        }
        ++errors;
        stream->Cancel();
        stream->Finish().IgnoreError();
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        if (!resume()) {
          stream->Cancel();
          stream->Finish().IgnoreError();
          --running;
          return;
        }
        stream = (*c)->OpenActionStream(run.session);
      }
      stream->Finish().IgnoreError();
      --running;
    });
  }
  // The fleet under way (or already done: then `under_way` still runs, once).
  while (acknowledged.load() < under_way_after && running.load() > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (under_way) under_way();
  released = true;
  for (std::thread& t : fleet) t.join();
  outcome.errors = errors;
  outcome.mismatches = mismatches;
  outcome.acknowledged = acknowledged;
  return outcome;
}

void ExpectFleetFinished(client::Client& client, const std::vector<FleetRun>& runs) {
  for (const FleetRun& run : runs) {
    absl::StatusOr<v1::Session> s = client.GetSession(run.session);
    ASSERT_TRUE(s.ok()) << s.status();
    for (const FleetRobot& robot : run.robots) {
      absl::StatusOr<v1::Robot> got = client.GetRobot(run.session, robot.id);
      ASSERT_TRUE(got.ok()) << got.status();
      EXPECT_EQ(got->seq(), robot.updates.size()) << run.session << " " << robot.id;
      EXPECT_EQ(got->decision().state(), robot.expected.back().state());
    }
  }
}

}  // namespace opportune::testing
