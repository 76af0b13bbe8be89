#include "core/planning/plan.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/planning/build_product.h"
#include "core/planning/improvement_probability.h"
#include "core/preferences/preference_export.h"
#include "core/util/parallel_for.h"

namespace opportune::planning {
namespace {

SolutionShape ShapeOf(const Product& p, const mdp::Mdp& m, size_t nodes,
                      bool improvement_probability, bool node_probabilities) {
  SolutionShape s;
  s.product_states = p.num_states();
  s.product_choices = p.num_choices();
  s.product_transitions = p.num_transitions();
  s.model_states = m.num_states();
  s.model_transitions = m.num_transitions();
  s.nodes = nodes;
  s.improvement_probability = improvement_probability;
  s.node_probabilities = node_probabilities;
  return s;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const Plan>> Plan::Solve(
    std::shared_ptr<const mdp::Mdp> model,
    std::shared_ptr<const preferences::PreferenceAutomaton> automaton,
    const SolveOptions& options) {
  std::shared_ptr<Plan> plan(new Plan());
  plan->model_ = std::move(model);
  plan->automaton_ = std::move(automaton);
  const mdp::Mdp& m = *plan->model_;
  absl::Time start = absl::Now();
  auto phase = [&](const char* name, double fraction) {
    const absl::Time now = absl::Now();
    if (!plan->phases_.empty()) {
      plan->phases_.back().seconds = absl::ToDoubleSeconds(now - start);
    }
    start = now;
    if (name != nullptr) {
      plan->phases_.push_back(PhaseTime{name, 0});
      if (options.progress) options.progress(name, fraction);
    }
  };

  phase("product", 0.0);
  ProductOptions product_options;
  product_options.max_states = options.max_product_states;
  product_options.starts = options.starts;
  product_options.should_stop = options.should_stop;
  product_options.threads = options.threads;
  absl::StatusOr<Product> product = BuildProduct(m, *plan->automaton_, product_options);
  if (!product.ok()) return product.status();
  plan->product_ = *std::move(product);
  const Product& p = plan->product_;
  const SolutionShape shape =
      ShapeOf(p, m, LocalNodes(p, *plan->automaton_).size(),
              options.improvement_probabilities, options.node_probabilities);
  if (absl::Status s = CheckSolveMemory(shape, options.max_solve_bytes); !s.ok()) {
    return s;
  }
  if (options.admit_memory != nullptr) {
    if (absl::Status s = options.admit_memory(shape); !s.ok()) return s;
  }

  phase("predecessors", 0.2);
  const Predecessors pred(p.graph(), ResolveThreads(options.threads));
  phase("node regions", 0.3);
  NodeRegionOptions region_options;
  region_options.should_stop = options.should_stop;
  region_options.threads = options.threads;
  absl::StatusOr<NodeRegions> regions =
      ComputeNodeRegions(p, *plan->automaton_, pred, region_options);
  if (!regions.ok()) return regions.status();
  plan->regions_ = *std::move(regions);
  phase("improvement", 0.8);
  ImprovementOptions improvement_options;
  improvement_options.max_rank = options.max_rank;
  improvement_options.should_stop = options.should_stop;
  improvement_options.threads = options.threads;
  absl::StatusOr<ImprovementSolution> improvement =
      SolveImprovement(p, plan->regions_, pred, improvement_options);
  if (!improvement.ok()) return improvement.status();
  plan->improvement_ = *std::move(improvement);
  if (options.improvement_probabilities || options.node_probabilities) {
    phase("probabilities", 0.9);
    const TransitionProbabilities probability = ProductProbabilities(p, m);
    const SolutionParts parts{p, m, plan->regions_, plan->improvement_};
    if (options.improvement_probabilities) {
      absl::StatusOr<MaxReachabilityResult> best = ImprovementProbability(
          parts, pred, probability, options.probability_epsilon, options.should_stop);
      if (!best.ok()) return best.status();
      plan->improvement_probability_ = *std::move(best);
    }
    if (options.node_probabilities) {
      absl::StatusOr<std::vector<MaxReachabilityResult>> per_node = NodeProbabilities(
          parts, pred, probability, options.probability_epsilon, options.should_stop);
      if (!per_node.ok()) return per_node.status();
      plan->node_probabilities_ = *std::move(per_node);
    }
  }
  phase(nullptr, 1.0);
  if (options.progress) options.progress("done", 1.0);
  return std::shared_ptr<const Plan>(std::move(plan));
}

absl::StatusOr<StateIndex> Plan::ProductState(mdp::StateIndex s, uint32_t q) const {
  if (s >= model_->num_states()) {
    return absl::InvalidArgumentError(absl::StrCat("state ", s,
                                                   " is out of range (the model has ",
                                                   model_->num_states(), " states)"));
  }
  const StateIndex v = product_.Find(s, q);
  if (v != Product::kNoProductState) return v;
  return absl::NotFoundError(
      absl::StrCat("state ", model_->StateName(s), " with automaton state ", q,
                   " is not reachable from the plan's start states"));
}

uint32_t Plan::Step(uint32_t q, mdp::StateIndex s) const {
  return automaton_->Step(q, product_.automaton_label[s]);
}

absl::StatusOr<StateIndex> Plan::StartState(mdp::StateIndex s) const {
  if (s >= model_->num_states()) {
    return absl::InvalidArgumentError(absl::StrCat("state ", s,
                                                   " is out of range (the model has ",
                                                   model_->num_states(), " states)"));
  }
  absl::StatusOr<StateIndex> v =
      ProductState(s, Step(preferences::PreferenceAutomaton::initial(), s));
  if (!v.ok()) {
    return absl::NotFoundError(absl::StrCat("the plan was not solved from ",
                                            model_->StateName(s),
                                            " (solve with it as a start state)"));
  }
  return v;
}

std::string Plan::NodeName(int local_node) const {
  if (local_node == kNoLocalNode) return "no node";
  return preferences::NodeLabel(automaton_->order(),
                                automaton_->node(regions_.nodes[local_node]));
}

std::string Plan::NodeSetName(const NodeSet& set) const {
  std::vector<std::string> names;
  for (int n : regions_.Members(set)) names.push_back(NodeName(n));
  return absl::StrCat("[", absl::StrJoin(names, ", "), "]");
}

SolutionShape Plan::shape() const {
  return ShapeOf(product_, *model_, size_t(regions_.num_nodes()),
                 improvement_probability_.has_value(), node_probabilities_.has_value());
}

mdp::ChoiceIndex Plan::ModelChoice(ChoiceIndex product_choice) const {
  return product_.ModelChoice(*model_, product_choice);
}

}  // namespace opportune::planning
