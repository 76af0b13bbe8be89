#include "core/planning/improvement_probability.h"

namespace opportune::planning {

TransitionProbabilities ProductProbabilities(const Product& product,
                                             const mdp::Mdp& model) {
  TransitionProbabilities probability(product.num_transitions());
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
    const SolutionParts& solution, double epsilon,
    const std::function<bool()>& should_stop) {
  const Predecessors pred(solution.product.graph());
  return ImprovementProbability(solution, pred,
                                ProductProbabilities(solution.product, solution.model),
                                epsilon, should_stop);
}

absl::StatusOr<MaxReachabilityResult> ImprovementProbability(
    const SolutionParts& solution, const Predecessors& pred,
    absl::Span<const double> probability, double epsilon,
    const std::function<bool()>& should_stop) {
  const Product& product = solution.product;
  const Bitset none(product.num_states());  // the top copy is reached by exits only
  const ExitRelation exits = solution.regions.Exits();
  MaxReachabilityQuery q;
  q.target = &none;
  q.enabled = &solution.improvement.enabled;
  q.exits = &exits;
  q.probability = probability.data();
  q.epsilon = epsilon;
  q.should_stop = should_stop;
  // SPI and SASI are this query's positive and almost-sure regions.
  q.positive = &solution.improvement.spi;
  q.almost_sure = &solution.improvement.sasi;
  return MaxReachability(product.graph(), pred, q);
}

absl::StatusOr<std::vector<MaxReachabilityResult>> NodeProbabilities(
    const SolutionParts& solution, double epsilon,
    const std::function<bool()>& should_stop) {
  const Predecessors pred(solution.product.graph());
  return NodeProbabilities(solution, pred,
                           ProductProbabilities(solution.product, solution.model),
                           epsilon, should_stop);
}

absl::StatusOr<std::vector<MaxReachabilityResult>> NodeProbabilities(
    const SolutionParts& solution, const Predecessors& pred,
    absl::Span<const double> probability, double epsilon,
    const std::function<bool()>& should_stop) {
  const Product& product = solution.product;
  std::vector<MaxReachabilityResult> out;
  for (const ReachabilityResult& secured : solution.regions.almost_sure) {
    MaxReachabilityQuery q;
    q.target = &secured.region;
    q.enabled = &solution.improvement.enabled;
    q.probability = probability.data();
    q.epsilon = epsilon;
    q.should_stop = should_stop;
    absl::StatusOr<MaxReachabilityResult> r = MaxReachability(product.graph(), pred, q);
    if (!r.ok()) return r.status();
    out.push_back(*std::move(r));
  }
  return out;
}

}  // namespace opportune::planning
