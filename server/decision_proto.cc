#include "server/decision_proto.h"

namespace opportune::server {

v1::Rule RuleToProto(planning::Rule rule) {
  switch (rule) {
    case planning::Rule::kSasi:
      return v1::RULE_SASI;
    case planning::Rule::kSpi:
      return v1::RULE_SPI;
    case planning::Rule::kAlmostSure:
      return v1::RULE_ALMOST_SURE;
    case planning::Rule::kNoWinningAction:
      return v1::RULE_NO_WINNING_ACTION;
  }
  return v1::RULE_UNSPECIFIED;
}

planning::Rule RuleFromProto(v1::Rule rule) {
  switch (rule) {
    case v1::RULE_SASI:
      return planning::Rule::kSasi;
    case v1::RULE_SPI:
      return planning::Rule::kSpi;
    case v1::RULE_ALMOST_SURE:
      return planning::Rule::kAlmostSure;
    default:
      return planning::Rule::kNoWinningAction;
  }
}

namespace {

v1::ProbabilityBounds Bounds(const planning::MaxReachabilityResult& r,
                             planning::StateIndex v) {
  v1::ProbabilityBounds out;
  out.set_lower(r.lo[v]);
  out.set_upper(r.hi[v]);
  return out;
}

}  // namespace

std::optional<v1::ProbabilityBounds> ImprovementProbabilityOf(const planning::Plan& plan,
                                                              planning::StateIndex v) {
  const planning::MaxReachabilityResult* best = plan.improvement_probability();
  if (best == nullptr) return std::nullopt;
  return Bounds(*best, v);
}

v1::Decision DecisionToProto(const planning::Plan& plan, const planning::Decision& d,
                             bool with_node_probabilities) {
  v1::Decision out;
  out.set_state(plan.model().StateName(d.model_state));
  out.set_automaton_state(d.automaton_state);
  out.set_rule(RuleToProto(d.rule));
  out.set_action(d.action);
  for (const std::string& a : d.actions) out.add_actions(a);
  if (d.aim != planning::kNoLocalNode) out.set_aim(plan.NodeName(d.aim));
  for (int n : d.improvement_targets) out.add_improvement_targets(plan.NodeName(n));
  for (int n : d.mp) out.add_secured(plan.NodeName(n));
  if (d.node != planning::kNoLocalNode) out.set_node(plan.NodeName(d.node));
  out.set_improved(d.improved);
  out.set_replanned(d.replanned);
  out.set_guaranteed(d.guaranteed);
  out.set_possible(d.possible);
  out.set_explanation(d.explanation);
  if (std::optional<v1::ProbabilityBounds> p =
          ImprovementProbabilityOf(plan, d.product_state)) {
    *out.mutable_improvement_probability() = *p;
  }
  if (with_node_probabilities) AddNodeProbabilities(plan, d, &out);
  return out;
}

void AddNodeProbabilities(const planning::Plan& plan, const planning::Decision& d,
                          v1::Decision* out) {
  const std::vector<planning::MaxReachabilityResult>* per_node =
      plan.node_probabilities();
  if (per_node == nullptr) return;
  for (int w : d.improvement_targets) {
    v1::NodeProbability* n = out->add_node_probabilities();
    n->set_node(plan.NodeName(w));
    *n->mutable_probability() =
        Bounds((*per_node)[static_cast<size_t>(w)], d.product_state);
  }
}

}  // namespace opportune::server
