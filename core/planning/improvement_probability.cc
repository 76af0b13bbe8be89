#include "core/planning/improvement_probability.h"

#include "absl/strings/str_cat.h"

namespace opportune::planning {

std::vector<double> ProductProbabilities(const Product& product, const mdp::Mdp& model) {
  std::vector<double> probability(product.num_transitions());
  const mdp::GraphView g = product.graph();
  for (ChoiceIndex c = 0; c < g.num_choices(); ++c) {
    // Normalized: a model's distributions sum to 1 only within its tolerance (1/3 as a
    // double three times is more than 1), and the bounds are certified for the
    // distribution the model means.
    double sum = 0;
    for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t) {
      probability[t] = model.probability(product.ModelTransition(model, c, t));
      sum += probability[t];
    }
    for (size_t t = g.transition_begin(c); t < g.transition_end(c); ++t)
      probability[t] /= sum;
  }
  return probability;
}

absl::StatusOr<MaxReachabilityResult> ImprovementProbability(
    const Plan& plan, double epsilon, const std::function<bool()>& should_stop) {
  const Predecessors pred(plan.product().graph());
  return ImprovementProbability(plan, pred, epsilon, should_stop);
}

absl::StatusOr<MaxReachabilityResult> ImprovementProbability(
    const Plan& plan, const Predecessors& pred, double epsilon,
    const std::function<bool()>& should_stop) {
  const Product& product = plan.product();
  const std::vector<double> probability = ProductProbabilities(product, plan.model());
  const Bitset none(product.num_states());  // the top copy is reached by exits only
  const ExitRelation exits = plan.regions().Exits();
  MaxReachabilityQuery q;
  q.target = &none;
  q.enabled = &plan.improvement().enabled;
  q.exits = &exits;
  q.probability = probability.data();
  q.epsilon = epsilon;
  q.should_stop = should_stop;
  // SPI and SASI are this query's positive and almost-sure regions.
  q.positive = &plan.improvement().spi;
  q.almost_sure = &plan.improvement().sasi;
  return MaxReachability(product.graph(), pred, q);
}

absl::StatusOr<MaxReachabilityResult> NodeProbability(
    const Plan& plan, int node, double epsilon,
    const std::function<bool()>& should_stop) {
  if (node < 0 || node >= plan.regions().num_nodes()) {
    return absl::InvalidArgumentError(absl::StrCat("no preference node ", node));
  }
  const Product& product = plan.product();
  const std::vector<double> probability = ProductProbabilities(product, plan.model());
  const Predecessors pred(product.graph());
  MaxReachabilityQuery q;
  q.target = &plan.regions().almost_sure[size_t(node)].region;
  q.enabled = &plan.improvement().enabled;
  q.probability = probability.data();
  q.epsilon = epsilon;
  q.should_stop = should_stop;
  return MaxReachability(product.graph(), pred, q);
}

}  // namespace opportune::planning
