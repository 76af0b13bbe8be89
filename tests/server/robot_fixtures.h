// What the in-process tests of robots share: the running example's plan, "replicas"
// (a registry and robot updates on one store), and updates a robot following the plan
// would send, drawn at random.
#ifndef OPPORTUNE_TESTS_SERVER_ROBOT_FIXTURES_H_
#define OPPORTUNE_TESTS_SERVER_ROBOT_FIXTURES_H_

#include <memory>
#include <random>
#include <string>

#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "gtest/gtest.h"
#include "opportune/v1/opportune.pb.h"
#include "server/plan_solver.h"
#include "server/robot_updates.h"
#include "server/session_registry.h"
#include "server/session_state.h"
#include "server/session_store.h"
#include "server/specification_compiler.h"
#include "tests/server/server_process.h"
#include "tests/support/never_stop.h"

namespace opportune::server {

inline constexpr char kStart[] = "x=2,y=1,battery=4";

// The running example's plan, solved as a session's is.
inline std::shared_ptr<const planning::Plan> SolvedPlan(SessionStore& store) {
  ServerLimits limits;
  SpecificationCompiler compiler(limits.automaton_cache_bytes);
  MemoryBudget memory(uint64_t{1} << 32);
  PlanSolver solver(store, compiler, limits, memory, nullptr);
  return solver.Solve(testing::RunningExampleRequest(), nullptr, testing::NeverStop)
      .value()
      .plan;
}

// What one server process holds: a registry and robot updates on the store.
struct Replica {
  Replica(SessionStore& store, std::shared_ptr<const planning::Plan> plan)
      : registry(store),
        updates(store, registry,
                [plan](SessionState&, const StopFn&)
                    -> absl::StatusOr<std::shared_ptr<const planning::Plan>> {
                  return plan;
                }) {}
  SessionRegistry registry;
  RobotUpdates updates;
};

inline std::shared_ptr<SessionState> NewSession(SessionStore& store,
                                                const std::string& id,
                                                const std::string& tenant) {
  auto session = std::make_shared<SessionState>();
  session->id = id;
  session->tenant = tenant;
  session->request = testing::RunningExampleRequest();
  EXPECT_TRUE(
      store.PutSession({id, tenant, 0, session->request.SerializeAsString()}).ok());
  return session;
}

inline v1::CreateRobotRequest StartAt(const std::string& state) {
  v1::CreateRobotRequest r;
  r.set_state(state);
  return r;
}

inline v1::GetActionRequest Update(const std::string& session, const std::string& robot,
                                   uint64_t seq, const std::string& state,
                                   const std::string& action) {
  v1::GetActionRequest u;
  u.set_session_id(session);
  u.set_robot_id(robot);
  u.set_seq(seq);
  u.set_state(state);
  u.set_action(action);
  return u;
}

// A successor of the oracle's current decision, drawn with `rng`: the update a robot
// following the plan would send.
struct Move {
  std::string state;
  std::string action;
  mdp::StateIndex next;
};
inline Move DrawMove(const planning::Plan& plan, const planning::Decision& d,
                     std::mt19937_64& rng) {
  const mdp::Mdp& m = plan.model();
  const mdp::ChoiceIndex c = d.choices[rng() % d.choices.size()];
  const mdp::StateIndex next = m.successor(
      m.transition_begin(c) + rng() % (m.transition_end(c) - m.transition_begin(c)));
  return {m.StateName(next), m.action(c), next};
}

inline bool SameDecision(const v1::Decision& a, const v1::Decision& b) {
  return a.SerializeAsString() == b.SerializeAsString();
}

}  // namespace opportune::server

#endif  // OPPORTUNE_TESTS_SERVER_ROBOT_FIXTURES_H_
