#include "core/planning/max_reachability.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <optional>

#include "absl/strings/str_cat.h"
#include "core/planning/strongly_connected_components.h"
#include "core/util/huge_page_allocator.h"

namespace opportune::planning {
namespace {

constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
// Widening of computed bounds against floating-point rounding: per exactly solved
// state, and per iterated component.
constexpr double kExactSlack = 1e-14;
constexpr double kIteratedSlack = 1e-12;

// What the solver works on: the states whose value is neither 0 nor 1 ("maybe"), the
// collapsed quotient over them, and the values fixed so far.
class Solver {
 public:
  Solver(mdp::GraphView m, const Predecessors& pred, const MaxReachabilityQuery& q,
         MaxReachabilityResult& out)
      : m_(m), pred_(pred), q_(q), out_(out), cls_(m.num_states(), kNone) {}

  absl::Status Run() {
    Precompute();
    CollapseEndComponents();
    BuildQuotient();
    if (absl::Status s = SolveComponents(); !s.ok()) return s;
    ChooseStrategy();
    return absl::OkStatus();
  }

 private:
  bool Enabled(ChoiceIndex c) const {
    return q_.enabled == nullptr || q_.enabled->Test(c);
  }
  bool Exits(StateIndex u, StateIndex v) const {
    return q_.exits != nullptr && q_.exits->Exits(u, v);
  }
  bool Maybe(StateIndex s) const { return cls_[s] != kNone; }

  // Step 1: the exact 0s and 1s, and the maybe states (numbered: cls_ holds their
  // position until the quotient renumbers them).
  void Precompute() {
    const size_t n = m_.num_states();
    ReachabilityQuery rq;
    rq.target = q_.target;
    rq.enabled = q_.enabled;
    rq.exits = q_.exits;
    ReachabilityResult computed_positive;
    ReachabilityResult computed_sure;
    if (q_.positive == nullptr) computed_positive = PositiveRegion(m_, pred_, rq);
    if (q_.almost_sure == nullptr) computed_sure = AlmostSureRegion(m_, pred_, rq);
    const ReachabilityResult& positive =
        q_.positive != nullptr ? *q_.positive : computed_positive;
    const ReachabilityResult& sure =
        q_.almost_sure != nullptr ? *q_.almost_sure : computed_sure;
    out_.positive = positive.region;
    out_.almost_sure = sure.region;
    out_.lo.assign(n, 0.0);
    out_.hi.assign(n, 0.0);
    out_.strategy.assign(n, kNoChoice);
    for (StateIndex s = 0; s < n; ++s) {
      if (q_.target->Test(s) || sure.region.Test(s)) {
        out_.lo[s] = out_.hi[s] = 1.0;
        if (!q_.target->Test(s)) out_.strategy[s] = sure.strategy[s];
      } else if (positive.region.Test(s)) {
        cls_[s] = static_cast<uint32_t>(maybe_.size());
        maybe_.push_back(s);
      }
    }
  }

  // Step 2: the maximal end components among the maybe states. A choice may stay in
  // one if it is enabled, exits nowhere and enters only maybe states; rounds remove
  // the choices that leave their state's component until none does.
  void CollapseEndComponents() {
    const auto k = static_cast<uint32_t>(maybe_.size());
    internal_ = Bitset(m_.num_choices());
    if (Acyclic()) {  // no end component: every maybe state is its own class
      num_classes_ = k;
      end_component_.assign(k, false);
      return;
    }
    for (const StateIndex s : maybe_) {
      for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
        if (!Enabled(c)) continue;
        bool stays = true;
        for (size_t t = m_.transition_begin(c); t < m_.transition_end(c) && stays; ++t) {
          const StateIndex v = m_.successor(t);
          stays = !Exits(s, v) && Maybe(v);
        }
        if (stays) internal_.Set(c);
      }
    }
    Components scc;
    for (bool changed = true; changed;) {
      std::vector<uint32_t> begin(k + 1, 0);
      std::vector<uint32_t> edges;
      for (uint32_t i = 0; i < k; ++i) {
        const StateIndex s = maybe_[i];
        for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
          if (!internal_.Test(c)) continue;
          for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
            edges.push_back(cls_[m_.successor(t)]);
          }
        }
        begin[i + 1] = static_cast<uint32_t>(edges.size());
      }
      scc = StronglyConnectedComponents(begin, edges);
      changed = false;
      for (uint32_t i = 0; i < k; ++i) {
        const StateIndex s = maybe_[i];
        for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
          if (!internal_.Test(c)) continue;
          for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
            if (scc.of[cls_[m_.successor(t)]] != scc.of[i]) {
              internal_.Reset(c);
              changed = true;
              break;
            }
          }
        }
      }
    }
    // A component is an end component iff one of its states kept an internal choice.
    std::vector<bool> is_end(scc.count, false);
    for (uint32_t i = 0; i < k; ++i) {
      const StateIndex s = maybe_[i];
      for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
        if (internal_.Test(c)) is_end[scc.of[i]] = true;
      }
    }
    // Quotient classes: one per end component, one per other maybe state.
    std::vector<uint32_t> class_of_component(scc.count, kNone);
    std::vector<uint32_t> class_of_state(k);
    for (uint32_t i = 0; i < k; ++i) {
      const uint32_t comp = scc.of[i];
      if (is_end[comp]) {
        if (class_of_component[comp] == kNone) {
          class_of_component[comp] = num_classes_++;
          end_component_.push_back(true);
          ++out_.end_components;
        }
        class_of_state[i] = class_of_component[comp];
      } else {
        class_of_state[i] = num_classes_++;
        end_component_.push_back(false);
      }
    }
    for (uint32_t i = 0; i < k; ++i) cls_[maybe_[i]] = class_of_state[i];
  }

  // Most products (battery models) have no cycle among the maybe states at all, hence
  // no end component: one search over every enabled choice shows it, and its
  // components are then the quotient's (SolveComponents reuses them).
  bool Acyclic() {
    const auto k = static_cast<uint32_t>(maybe_.size());
    std::vector<uint32_t> begin(k + 1, 0);
    std::vector<uint32_t> edges;
    bool self_loop = false;
    for (uint32_t i = 0; i < k; ++i) {
      const StateIndex s = maybe_[i];
      for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
        if (!Enabled(c)) continue;
        for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
          const StateIndex v = m_.successor(t);
          if (Exits(s, v) || !Maybe(v)) continue;
          edges.push_back(cls_[v]);
          self_loop = self_loop || v == s;
        }
      }
      begin[i + 1] = static_cast<uint32_t>(edges.size());
    }
    if (self_loop) return false;
    Components components = StronglyConnectedComponents(begin, edges);
    if (components.count != k) return false;
    acyclic_components_ = std::move(components);
    return true;
  }

  // The quotient's choices: per class, its members' enabled choices that do not stay
  // (rows of one array, in state order within a class).
  void BuildQuotient() {
    choice_begin_.assign(num_classes_ + 1, 0);
    for (const StateIndex s : maybe_) {
      for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
        if (Enabled(c) && !internal_.Test(c)) ++choice_begin_[cls_[s] + 1];
      }
    }
    for (uint32_t k = 0; k < num_classes_; ++k) choice_begin_[k + 1] += choice_begin_[k];
    choices_.resize(choice_begin_[num_classes_]);
    std::vector<uint32_t> next(choice_begin_.begin(), choice_begin_.end() - 1);
    for (const StateIndex s : maybe_) {
      for (ChoiceIndex c = m_.choice_begin(s); c < m_.choice_end(s); ++c) {
        if (Enabled(c) && !internal_.Test(c)) choices_[next[cls_[s]]++] = c;
      }
    }
    lo_.assign(num_classes_, 0.0);
    hi_.assign(num_classes_, 1.0);
    best_.assign(num_classes_, kNoChoice);
  }
  // The quotient's choices of class k.
  const ChoiceIndex* ChoicesBegin(uint32_t k) const {
    return choices_.data() + choice_begin_[k];
  }
  const ChoiceIndex* ChoicesEnd(uint32_t k) const {
    return choices_.data() + choice_begin_[k + 1];
  }

  // Over choice c's transitions, the sums of p * value for both bounds, where value is
  // 1 for an exit, the bound of a maybe successor's class (0 for class `self`, whose
  // probability is `stay`), and the fixed value otherwise. One pass for both bounds:
  // reading the transitions is the cost.
  struct Sums {
    double lo = 0;
    double hi = 0;
    double stay = 0;
  };
  Sums Sum(ChoiceIndex c, uint32_t self) const {
    const StateIndex u = m_.state_of_choice(c);
    Sums sum;
    for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
      const StateIndex v = m_.successor(t);
      const double p = q_.probability[t];
      if (Exits(u, v)) {
        sum.lo += p;
        sum.hi += p;
      } else if (Maybe(v)) {
        const uint32_t k = cls_[v];
        if (k == self) {
          sum.stay += p;
        } else {
          sum.lo += p * lo_[k];
          sum.hi += p * hi_[k];
        }
      } else {
        sum.lo += p * out_.lo[v];  // fixed: lo = hi
        sum.hi += p * out_.lo[v];
      }
    }
    return sum;
  }

  // Step 3: components of the quotient, successors first.
  absl::Status SolveComponents() {
    if (acyclic_components_.has_value()) return Solve(*acyclic_components_);
    std::vector<uint32_t> begin(num_classes_ + 1, 0);
    std::vector<uint32_t> edges;
    for (uint32_t k = 0; k < num_classes_; ++k) {
      for (const ChoiceIndex* c = ChoicesBegin(k); c != ChoicesEnd(k); ++c) {
        for (size_t t = m_.transition_begin(*c); t < m_.transition_end(*c); ++t) {
          const StateIndex v = m_.successor(t);
          if (!Exits(m_.state_of_choice(*c), v) && Maybe(v)) edges.push_back(cls_[v]);
        }
      }
      begin[k + 1] = static_cast<uint32_t>(edges.size());
    }
    return Solve(StronglyConnectedComponents(begin, edges));
  }

  absl::Status Solve(const Components& scc) {
    out_.components = scc.count;
    // The classes of each component, rows of one array in component order.
    std::vector<uint32_t> component_begin(scc.count + 1, 0);
    for (uint32_t k = 0; k < num_classes_; ++k) ++component_begin[scc.of[k] + 1];
    for (uint32_t i = 0; i < scc.count; ++i) component_begin[i + 1] += component_begin[i];
    std::vector<uint32_t> classes(num_classes_);
    std::vector<uint32_t> next(component_begin.begin(), component_begin.end() - 1);
    for (uint32_t k = 0; k < num_classes_; ++k) classes[next[scc.of[k]]++] = k;
    for (uint32_t i = 0; i < scc.count; ++i) {
      const uint32_t* first = classes.data() + component_begin[i];
      const uint32_t* last = classes.data() + component_begin[i + 1];
      if (last - first == 1) {
        SolveOne(*first);
      } else if (absl::Status s = Iterate(first, last); !s.ok()) {
        return s;
      }
    }
    for (const StateIndex s : maybe_) {
      out_.lo[s] = lo_[cls_[s]];
      out_.hi[s] = hi_[cls_[s]];
    }
    return absl::OkStatus();
  }

  // A class alone in its component: v = max over choices of r / (1 - q), q the
  // choice's probability of staying in the class (below 1: staying for sure would be
  // an end component, collapsed).
  // Its greedy choice (step 4) is the one of the best lower bound, known here already.
  void SolveOne(uint32_t k) {
    double lo = 0;
    double hi = 0;
    ChoiceIndex best = kNoChoice;
    double best_value = -1;
    for (const ChoiceIndex* choice = ChoicesBegin(k); choice != ChoicesEnd(k); ++choice) {
      const Sums sum = Sum(*choice, k);
      const double value = sum.lo / (1 - sum.stay);
      if (value > best_value) {
        best_value = value;
        best = *choice;
      }
      lo = std::max(lo, value);
      hi = std::max(hi, sum.hi / (1 - sum.stay));
    }
    best_[k] = best;
    lo_[k] = std::max(0.0, lo - kExactSlack);
    hi_[k] = std::min(1.0, hi + kExactSlack);
  }

  // Interval iteration over one component: Gauss-Seidel sweeps of both bounds until
  // every gap is at most epsilon.
  absl::Status Iterate(const uint32_t* first, const uint32_t* last) {
    ++out_.iterated_components;
    for (const uint32_t* k = first; k != last; ++k) {
      lo_[*k] = 0;
      hi_[*k] = 1;
    }
    for (;;) {
      if (q_.should_stop && q_.should_stop()) {
        return absl::CancelledError(
            "cancelled while computing improvement probabilities");
      }
      ++out_.sweeps;
      double gap = 0;
      for (const uint32_t* kp = first; kp != last; ++kp) {
        const uint32_t k = *kp;
        double lo = 0;
        double hi = 0;
        for (const ChoiceIndex* c = ChoicesBegin(k); c != ChoicesEnd(k); ++c) {
          const Sums sum = Sum(*c, kNone);
          lo = std::max(lo, sum.lo);
          hi = std::max(hi, sum.hi);
        }
        lo_[k] = std::max(lo_[k], lo);  // monotone: rounding never undoes progress
        hi_[k] = std::min(hi_[k], hi);
        gap = std::max(gap, hi_[k] - lo_[k]);
      }
      if (gap <= q_.epsilon - 2 * kIteratedSlack) break;
    }
    for (const uint32_t* k = first; k != last; ++k) {
      lo_[*k] = std::max(0.0, lo_[*k] - kIteratedSlack);
      hi_[*k] = std::min(1.0, hi_[*k] + kIteratedSlack);
    }
    return absl::OkStatus();
  }

  // Step 4: greedy for the lower bounds in the quotient; inside an end component, the
  // members walk to the one that owns the chosen leaving choice.
  void ChooseStrategy() {
    for (uint32_t k = 0; k < num_classes_; ++k) {
      ChoiceIndex best = best_[k];  // solved alone: chosen then
      if (best == kNoChoice) {      // iterated: greedy for the final lower bounds
        double best_value = -1;
        for (const ChoiceIndex* choice = ChoicesBegin(k); choice != ChoicesEnd(k);
             ++choice) {
          const Sums sum = Sum(*choice, k);
          const double value = sum.lo / (1 - sum.stay);
          if (value > best_value) {
            best_value = value;
            best = *choice;
          }
        }
      }
      if (best == kNoChoice) continue;
      const StateIndex owner = m_.state_of_choice(best);
      out_.strategy[owner] = best;
      if (!end_component_[k]) continue;
      // Breadth-first backwards from the owner over the component's own choices:
      // each member takes a choice that can get it one step closer.
      std::deque<StateIndex> queue = {owner};
      while (!queue.empty()) {
        const StateIndex v = queue.front();
        queue.pop_front();
        for (const ChoiceIndex* c = pred_.begin(v); c != pred_.end(v); ++c) {
          const StateIndex w = m_.state_of_choice(*c);
          if (!internal_.Test(*c) || cls_[w] != k || out_.strategy[w] != kNoChoice)
            continue;
          out_.strategy[w] = *c;
          queue.push_back(w);
        }
      }
    }
  }

  mdp::GraphView m_;
  const Predecessors& pred_;
  const MaxReachabilityQuery& q_;
  MaxReachabilityResult& out_;
  // The arrays per state, class or choice come from the huge-page block cache, as the
  // product's do: a solve that allocated them fresh paid as much in page faults.
  HugeVector<StateIndex> maybe_;
  HugeVector<uint32_t> cls_;  // per state: its quotient class, kNone if not maybe
  Bitset internal_;           // per choice: stays in a maximal end component
  uint32_t num_classes_ = 0;
  std::vector<bool> end_component_;               // per class
  std::optional<Components> acyclic_components_;  // set when there is no cycle
  HugeVector<uint32_t> choice_begin_;             // per class, and one past the last
  HugeVector<ChoiceIndex> choices_;  // the quotient's choices, class by class
  HugeVector<double> lo_;            // per class
  HugeVector<double> hi_;
  HugeVector<ChoiceIndex> best_;  // per class solved alone: its greedy choice
};

}  // namespace

absl::StatusOr<MaxReachabilityResult> MaxReachability(mdp::GraphView m,
                                                      const Predecessors& pred,
                                                      const MaxReachabilityQuery& q) {
  if (q.target == nullptr || q.probability == nullptr) {
    return absl::InvalidArgumentError("MaxReachability needs a target and probabilities");
  }
  if (!(q.epsilon > 0 && q.epsilon < 1) || q.epsilon < 1e-10) {
    return absl::InvalidArgumentError(
        absl::StrCat("epsilon must be in [1e-10, 1), not ", q.epsilon,
                     " (below 1e-10 the bounds' floating-point slack would exceed it)"));
  }
  MaxReachabilityResult out;
  Solver solver(m, pred, q, out);
  if (absl::Status s = solver.Run(); !s.ok()) return s;
  return out;
}

}  // namespace opportune::planning
