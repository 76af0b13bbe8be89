#include "server/session_views.h"

#include "server/decision_proto.h"

namespace opportune::server {

v1::Session SummarizeSolved(const SolvedPlan& solved, planning::Mode mode) {
  const planning::Plan& plan = *solved.plan;
  v1::Session summary;
  summary.set_model_sha256(solved.model_sha256);
  summary.set_specification_hash(plan.automaton().order().hash());
  v1::Sizes* sizes = summary.mutable_sizes();
  sizes->set_model_states(plan.model().num_states());
  sizes->set_model_transitions(plan.model().num_transitions());
  sizes->set_product_states(plan.product().num_states());
  sizes->set_product_transitions(plan.product().num_transitions());
  sizes->set_preference_nodes(plan.regions().num_nodes());
  sizes->set_automaton_states(plan.automaton().num_states());
  for (int n = 0; n < plan.regions().num_nodes(); ++n) {
    v1::PreferenceNodeInfo* node = summary.add_nodes();
    node->set_id(n);
    node->set_name(plan.NodeName(n));
    for (int m = 0; m < plan.regions().num_nodes(); ++m) {
      if (plan.regions().Better(m, n)) node->add_better(m);
    }
  }
  for (mdp::StateIndex s : plan.model().initial_states()) {
    planning::Executor executor(solved.plan, mode);
    absl::StatusOr<planning::Decision> d = executor.Start(s);
    if (!d.ok()) continue;  // not among the session's starts
    v1::StartSummary* start = summary.add_initial();
    start->set_state(plan.model().StateName(s));
    for (int n : d->mp) start->add_securable(plan.NodeName(n));
    start->set_rule(RuleToProto(d->rule));
    start->set_action(d->action);
    start->set_guaranteed(d->guaranteed);
    start->set_possible(d->possible);
    if (std::optional<v1::ProbabilityBounds> p =
            ImprovementProbabilityOf(plan, d->product_state)) {
      *start->mutable_improvement_probability() = *p;
    }
  }
  summary.set_automaton_cache_hit(solved.automaton_cache_hit);
  summary.set_plan_cache_hit(solved.plan_cache_hit);
  for (const planning::PhaseTime& p : plan.phases()) {
    v1::PhaseTime* phase = summary.add_phases();
    phase->set_phase(p.phase);
    phase->set_seconds(p.seconds);
  }
  summary.set_solve_seconds(solved.seconds);
  return summary;
}

v1::Robot RobotProto(const std::string& session_id, const std::string& robot_id,
                     uint64_t seq, int mode, const v1::Decision& decision) {
  v1::Robot out;
  out.set_session_id(session_id);
  out.set_robot_id(robot_id);
  out.set_seq(seq);
  out.set_mode(static_cast<v1::Mode>(mode));
  *out.mutable_decision() = decision;
  return out;
}

}  // namespace opportune::server
