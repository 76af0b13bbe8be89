// A solved planning problem: the product of a model with a preference automaton, the
// winning regions of every preference node, the improvement MDP's SPI and SASI
// strategies and the improvement ranks. Built once by Solve, then immutable and
// shared by every executor (and every robot) that plans on it.
#ifndef OPPORTUNE_CORE_PLANNING_PLAN_H_
#define OPPORTUNE_CORE_PLANNING_PLAN_H_

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mdp/mdp.h"
#include "core/planning/improvement.h"
#include "core/planning/max_reachability.h"
#include "core/planning/node_regions.h"
#include "core/planning/product.h"
#include "core/planning/solve_memory.h"
#include "core/preferences/preference_automaton.h"

namespace opportune::planning {

struct SolveOptions {
  // Model states to plan from (fresh automaton); empty: the model's initial states.
  std::vector<mdp::StateIndex> starts;
  size_t max_product_states = size_t{1} << 28;
  int max_rank = 8;
  // Polled inside every phase, by one thread at a time.
  std::function<bool()> should_stop;
  // Threads for the phases whose parts are independent (the nodes' regions, the
  // improvement chains); 0: one per core. The plan does not depend on it.
  int threads = 0;
  // Called when a phase starts, with the phase's name and the fraction done overall.
  std::function<void(absl::string_view phase, double fraction)> progress;
  // Also compute p*(v), the maximal probability of an improvement from each product
  // state, certified to `probability_epsilon` (ImprovementProbability): what the
  // max-probability executor mode plays by.
  bool improvement_probabilities = false;
  // Also compute p*_W(v) for every node W (NodeProbabilities): what decisions report
  // per node on request.
  bool node_probabilities = false;
  double probability_epsilon = 1e-6;
  // Memory the solve may take at its peak (PeakSolveBytes), checked once the product
  // is built and its nodes are known, before anything per node is allocated; 0: no
  // budget. Over it: RESOURCE_EXHAUSTED with the payload kSolveMemoryPayload.
  uint64_t max_solve_bytes = 0;
  // Called at the same point, once the solve is within max_solve_bytes, with what it
  // will hold: a non-OK answer (a process-wide memory budget that cannot take it)
  // ends the solve with that status before anything per node is allocated.
  std::function<absl::Status(const SolutionShape& shape)> admit_memory;
};

struct PhaseTime {
  std::string phase;
  double seconds = 0;
};

class Plan {
 public:
  static absl::StatusOr<std::shared_ptr<const Plan>> Solve(
      std::shared_ptr<const mdp::Mdp> model,
      std::shared_ptr<const preferences::PreferenceAutomaton> automaton,
      const SolveOptions& options = {});

  const mdp::Mdp& model() const { return *model_; }
  const preferences::PreferenceAutomaton& automaton() const { return *automaton_; }
  const Product& product() const { return product_; }
  const NodeRegions& regions() const { return regions_; }
  const ImprovementSolution& improvement() const { return improvement_; }
  // p*(v) with its strategy, or nullptr if not asked for (SolveOptions).
  const MaxReachabilityResult* improvement_probability() const {
    return improvement_probability_.has_value() ? &*improvement_probability_ : nullptr;
  }
  // p*_W(v) per local node W (index W), or nullptr if not asked for (SolveOptions).
  const std::vector<MaxReachabilityResult>* node_probabilities() const {
    return node_probabilities_.has_value() ? &*node_probabilities_ : nullptr;
  }
  const std::vector<PhaseTime>& phases() const { return phases_; }
  // Its sizes; HeldBytes(shape()) is what it holds in memory.
  SolutionShape shape() const;

  // The product state of (model state, automaton state), or NOT_FOUND when the pair is
  // not reachable from the plan's starts.
  absl::StatusOr<StateIndex> ProductState(mdp::StateIndex s, uint32_t q) const;
  // The product state of a fresh start at s: (s, delta(q0, L(s))).
  absl::StatusOr<StateIndex> StartState(mdp::StateIndex s) const;
  // The automaton state after reading the label of model state s from q.
  uint32_t Step(uint32_t q, mdp::StateIndex s) const;

  // "{B, E}" or "nothing satisfied" for a local node.
  std::string NodeName(int local_node) const;
  std::string NodeSetName(const NodeSet& set) const;
  // The model choice a product choice stands for (same position at the state).
  mdp::ChoiceIndex ModelChoice(ChoiceIndex product_choice) const;

 private:
  Plan() = default;

  std::shared_ptr<const mdp::Mdp> model_;
  std::shared_ptr<const preferences::PreferenceAutomaton> automaton_;
  Product product_;
  NodeRegions regions_;
  ImprovementSolution improvement_;
  std::optional<MaxReachabilityResult> improvement_probability_;
  std::optional<std::vector<MaxReachabilityResult>> node_probabilities_;
  std::vector<PhaseTime> phases_;
};

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_PLAN_H_
