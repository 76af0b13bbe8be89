// The online executor of one robot (notes, section 6): it is told the robot's observed
// model state after every step, tracks the automaton state itself, and answers with the
// actions to take and why. After a step that is an improvement (and at the start, and
// whenever the committed rule no longer applies) it plans again: SASI if it is defined
// at the state; else SPI if the mode allows positive-probability improvement; else the
// almost-sure strategy of a most-preferred node of Z_v; else there is no winning action.
//
// Not thread-safe (one executor per robot); the Plan it uses is shared and immutable.
#ifndef OPPORTUNE_CORE_PLANNING_EXECUTOR_H_
#define OPPORTUNE_CORE_PLANNING_EXECUTOR_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/planning/plan.h"

namespace opportune::planning {

enum class Rule {
  kSasi,             // safe and almost-surely improving
  kSpi,              // safe and positively improving
  kAlmostSure,       // the almost-sure strategy of a most-preferred securable node
  kNoWinningAction,  // nothing can be secured: every action is allowed
};
const char* RuleName(Rule rule);  // "SASI", "SPI", "almost-sure", "no winning action"

enum class Mode {
  kAlmostSureOnly,  // SASI, else the almost-sure fallback
  kAllowPositive,   // SASI, else SPI, else the almost-sure fallback
  // SASI, else the SPI action of highest improvement probability p* (the plan must be
  // solved with SolveOptions::improvement_probabilities), else the fallback.
  kMaxProbability,
};

struct Decision {
  mdp::StateIndex model_state = 0;
  uint32_t automaton_state = 0;
  StateIndex product_state = 0;
  Rule rule = Rule::kNoWinningAction;
  // Permissive: every action that keeps the rule's guarantee, as model choices and
  // names; `action` is the canonical one (the first of a progressing strategy).
  std::vector<mdp::ChoiceIndex> choices;
  std::vector<std::string> actions;
  std::string action;
  // The almost-sure fallback's node, or kNoLocalNode for SASI / SPI (which aim at
  // any improvement: `improvement_targets`).
  int aim = kNoLocalNode;
  // Nodes better than some node of MP(Z_v) that a strategy never worsening can secure
  // from here with positive probability (the nodes with p*_W(v) > 0, in the
  // improvement MDP, where SPI and SASI play). Nodes that only a worsening leads to
  // are not listed. Improvement is judged step by step, so this is not "where p* > 0
  // leads": p* > 0 with no node listed happens (docs/algorithms.md, "Improvement is
  // not transitive"), and the explanation then says so.
  std::vector<int> improvement_targets;
  std::vector<int> mp;      // MP(Z_v): the best securable nodes now
  int node = kNoLocalNode;  // the node of the state itself
  bool improved = false;    // the step into this state was an improvement
  bool replanned = false;
  int guaranteed = 0;  // improvements guaranteed in sequence from here (almost surely)
  int possible = 0;    // improvements possible in sequence (positive probability)
  // p*(v): the best probability of an improvement from here (its certified lower
  // bound), or -1 when the plan was solved without probabilities.
  double improvement_probability = -1;
  std::string explanation;
};

class Executor {
 public:
  Executor(std::shared_ptr<const Plan> plan, Mode mode);

  // Starts (or restarts) at a model state with nothing read yet.
  absl::StatusOr<Decision> Start(mdp::StateIndex model_state);
  // Re-synchronises to a model state and an automaton state (e.g. restored robots).
  absl::StatusOr<Decision> Resync(mdp::StateIndex model_state, uint32_t automaton_state);
  // Restores a robot exactly as it was after a decision (e.g. after a server restart):
  // the same state, the committed rule and aim; the decision is the one given then.
  // FAILED_PRECONDITION if that rule does not apply at the state (another plan).
  absl::StatusOr<Decision> Restore(mdp::StateIndex model_state, uint32_t automaton_state,
                                   Rule rule, int aim, bool improved);
  // The robot took `action` (by name; empty: any of the last decision's actions) and
  // is now observed at `next`. FAILED_PRECONDITION if the model gives that observation
  // probability 0 (the executor keeps its state); INVALID_ARGUMENT for an unknown action.
  absl::StatusOr<Decision> Observe(mdp::StateIndex next, const std::string& action = "");

  const std::optional<Decision>& last() const { return last_; }
  const Plan& plan() const { return *plan_; }
  Mode mode() const { return mode_; }

 private:
  // FAILED_PRECONDITION for the max-probability mode on a plan without probabilities.
  absl::Status CheckMode() const;
  Decision Decide(StateIndex v, bool improved, bool force_replan);
  // The almost-sure fallback's aim among MP(Z_v) (non-empty).
  int FallbackAim(const std::vector<int>& mp) const;

  std::shared_ptr<const Plan> plan_;
  Mode mode_;
  std::optional<Decision> last_;
};

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_EXECUTOR_H_
