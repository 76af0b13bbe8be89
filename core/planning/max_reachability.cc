#include "core/planning/max_reachability.h"

#include <algorithm>
#include <bit>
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

// Sound rounding (docs/algorithms.md, "Certified bounds"). Every bound is a sum of
// products p * v over a choice's transitions divided by the sum of the p: both are
// accumulated with their exact rounding errors (error-free transformations), so the
// quotient is known to within one unit in the last place, and it is then moved one
// unit outward, or not at all when no operation rounded (deterministic steps, powers
// of two: long chains of them stay exact).
//
// Knuth's TwoSum: s + e == a + b exactly.
inline void TwoSum(double a, double b, double& s, double& e) {
  s = a + b;
  const double bb = s - a;
  e = (a - (s - bb)) + (b - bb);
}
// x + e == a * b exactly, without underflow (the accumulator flags tiny products).
// With a fused multiply-add one instruction; without (x86-64-v2 has none, and then
// nothing can be contracted either) Dekker's product over Veltkamp's halves.
inline void TwoProduct(double a, double b, double& x, double& e) {
  x = a * b;
#if defined(__FMA__) || defined(__ARM_FEATURE_FMA)
  e = std::fma(a, b, -x);
#else
  constexpr double kSplit = 134217729.0;  // 2^27 + 1
  const double ca = kSplit * a;
  const double ah = ca - (ca - a);
  const double al = a - ah;
  const double cb = kSplit * b;
  const double bh = cb - (cb - b);
  const double bl = b - bh;
  e = ((ah * bh - x) + ah * bl + al * bh) + al * bl;
#endif
}

// Terms below kTiny may have lost bits to underflow, which the error terms do not
// see (at most 2^-950 each): a quotient that involves one is widened to [0, 2 kSmall]
// when below kSmall (it is then below 2 kSmall), moved one unit when its denominator
// is at least kLarge (what the error terms miss is then far below a unit), and to
// [0, 1] otherwise (probabilities below 1e-270 leaving with less than 1e-30: the
// final width check reports it).
constexpr double kTiny = 0x1p-900;
constexpr double kSmall = 0x1p-700;
constexpr double kLarge = 0x1p-100;
// What the rounding of one state solved alone can add to a width: its quotient is
// within one unit in the last place (of a value at most 1: 2^-53) and moves one unit
// outward on either side.
constexpr double kRoundingPerComponent = 0x3p-53;
// The part of epsilon the iterated components may share: the rest covers what the
// bounds kept tiny (kSmall) and what subtracting two bounds rounds.
constexpr double kEpsilonShare = 1 - 1e-6;

// A compensated sum (Ogita, Rump and Oishi's Dot2): sum + error is the exact sum of
// what was added within a relative 2^-100 or so, `inexact` whether anything rounded
// at all, `tiny` whether a term was below kTiny.
struct Accumulator {
  double sum = 0;
  double error = 0;
  bool inexact = false;
  bool tiny = false;

  void Add(double p) {
    double s, e;
    TwoSum(sum, p, s, e);
    tiny |= p < kTiny && p != 0;
    sum = s;
    error += e;
    inexact |= e != 0;
  }
  void AddProduct(double p, double v) {
    double x, e1, s, e2;
    TwoProduct(p, v, x, e1);
    tiny |= x < kTiny && p != 0 && v != 0;
    TwoSum(sum, x, s, e2);
    sum = s;
    error += e1 + e2;
    inexact |= (e1 != 0) | (e2 != 0);
  }
};

// numerator / denominator (both nonnegative, the numerator at most the denominator)
// to within one unit in the last place, and whether it is exact.
struct Quotient {
  double value = 0;
  bool exact = true;
  bool tiny = false;
  bool lost = false;  // tiny terms over a tiny denominator: nothing is known
};
Quotient Divide(const Accumulator& numerator, const Accumulator& denominator) {
  Quotient out;
  out.tiny = numerator.tiny || denominator.tiny;
  out.lost = out.tiny && denominator.sum < kLarge;
  if (numerator.sum == 0 && numerator.error == 0 && !out.tiny) return out;  // exact 0
  const double q = numerator.sum / denominator.sum;
  // The division's remainder is a double and comes out exactly (Sterbenz: q *
  // denominator is within a factor 2 of the numerator).
  double x, e;
  TwoProduct(q, denominator.sum, x, e);
  const double remainder = (numerator.sum - x) - e;
  out.exact = !numerator.inexact && !denominator.inexact && remainder == 0 && !out.tiny;
  out.value = out.exact ? q
                        : q + (remainder + numerator.error - q * denominator.error) /
                                  denominator.sum;
  return out;
}

// The neighbours of a double in [0, 1] (bit patterns of nonnegative doubles are
// ordered as their values).
inline double Below(double x) {
  return x > 0 ? std::bit_cast<double>(std::bit_cast<uint64_t>(x) - 1) : 0.0;
}
inline double Above(double x) {
  return x < 1 ? std::bit_cast<double>(std::bit_cast<uint64_t>(x) + 1) : 1.0;
}
inline double RoundDown(const Quotient& q) {
  if (q.exact) return q.value;
  if (q.lost || (q.tiny && q.value < kSmall)) return 0;
  return Below(q.value);
}
inline double RoundUp(const Quotient& q) {
  if (q.exact) return q.value;
  if (q.lost) return 1;
  if (q.tiny && q.value < kSmall) return 2 * kSmall;
  return Above(q.value);
}
// Whether p * v / p is exact for every v in [0, 1] that is not tiny: p a power of two.
inline bool PowerOfTwo(double p) {
  return p > 0 && (std::bit_cast<uint64_t>(p) & ((uint64_t{1} << 52) - 1)) == 0;
}

absl::Status CannotCertify(double epsilon, const std::string& why) {
  return absl::OutOfRangeError(
      absl::StrCat("cannot certify the probabilities to within epsilon = ", epsilon,
                   " in double precision: ", why, "; a larger epsilon can be certified"));
}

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
    // The widths add up to at most epsilon by construction (Budget), but for what it
    // leaves out: chains of more than epsilon / kRoundingPerComponent components
    // that round (3e5 at 1e-10) where nothing is iterated, and terms below 1e-270.
    // This says so rather than certify too wide.
    for (const StateIndex s : maybe_) {
      if (!(out_.hi[s] - out_.lo[s] <= q_.epsilon)) {
        return CannotCertify(q_.epsilon, absl::StrCat("state ", s, " is left with [",
                                                      out_.lo[s], ", ", out_.hi[s], "]"));
      }
    }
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
    ReachabilityResult computed_sure;
    if (q_.positive == nullptr) computed_positive_ = PositiveRegion(m_, pred_, rq);
    if (q_.almost_sure == nullptr) computed_sure = AlmostSureRegion(m_, pred_, rq);
    positive_ = q_.positive != nullptr ? q_.positive : &computed_positive_;
    const ReachabilityResult& positive = *positive_;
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

  // Over choice c's transitions but those into class `self` (the mass that stays,
  // left out), the sums of p * value for both bounds, where value is 1 for an exit,
  // the bound of a maybe successor's class, and the fixed value (0 or 1) otherwise;
  // and the sum of p, by which they are divided (a choice's doubles need not sum to
  // 1: the distribution meant is the normalized one). Summing what leaves rather than
  // subtracting what stays from 1 keeps a state that almost surely stays put exact:
  // 1 - stay would cancel. One pass for both bounds: reading the transitions is the
  // cost.
  struct Sums {
    Accumulator lo;
    Accumulator hi;
    Accumulator mass;
  };
  Sums Sum(ChoiceIndex c, uint32_t self) const {
    const StateIndex u = m_.state_of_choice(c);
    Sums sum;
    for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
      const StateIndex v = m_.successor(t);
      const double p = q_.probability[t];
      if (Exits(u, v)) {
        sum.lo.Add(p);
        sum.hi.Add(p);
      } else if (Maybe(v)) {
        const uint32_t k = cls_[v];
        if (k == self) continue;
        sum.lo.AddProduct(p, lo_[k]);
        sum.hi.AddProduct(p, hi_[k]);
      } else if (out_.lo[v] != 0) {  // fixed: lo = hi, 0 or 1
        sum.lo.Add(p);
        sum.hi.Add(p);
      }
      sum.mass.Add(p);
    }
    return sum;
  }

  // The positive strategy of the query (SPI's, for the improvement MDP): where the
  // lower bound is 0 the strategy plays it, so that a state with a positive maximum
  // never gets a choice of probability 0.
  ChoiceIndex PositiveChoice(StateIndex s) const { return positive_->strategy[s]; }

  // Step 3: components of the quotient, successors first.
  absl::Status SolveComponents() {
    if (acyclic_components_.has_value()) return Solve(*acyclic_components_, {}, {});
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
    const Components scc = StronglyConnectedComponents(begin, edges);
    return Solve(scc, begin, edges);
  }

  // Whether the single class k is solved without rounding whatever its successors'
  // bounds are: each of its choices leaves by one transition of probability a power
  // of two (deterministic steps), so p * v / p is v.
  bool SolvedExactly(uint32_t k) const {
    for (const ChoiceIndex* c = ChoicesBegin(k); c != ChoicesEnd(k); ++c) {
      int leaving = 0;
      for (size_t t = m_.transition_begin(*c); t < m_.transition_end(*c); ++t) {
        const StateIndex v = m_.successor(t);
        if (!Exits(m_.state_of_choice(*c), v) && Maybe(v) && cls_[v] == k) continue;
        if (++leaving > 1 || !PowerOfTwo(q_.probability[t])) return false;
      }
    }
    return true;
  }

  // The precision budget (docs/algorithms.md, "Certified bounds"). Along any chain of
  // components the widths add up: a component solved alone adds what it rounds (at
  // most kRoundingPerComponent, nothing when exact), an iterated one what it stops
  // short of its successors' widths. Per component, over the chains that end in it
  // from above: `iterated_above` the most iterated components on one (itself
  // included), `rounding_above` the most components solved alone that may round (not
  // itself). An iterated component takes 1 / iterated_above of what epsilon leaves
  // after its successors' widths and the rounding reserved for the components above,
  // so whatever the depth the widths add up to at most epsilon, and each iterated
  // component gets at least epsilon / (the most iterated components on a chain).
  void Budget(const Components& scc, const std::vector<uint32_t>& component_begin,
              const std::vector<uint32_t>& classes, const std::vector<uint32_t>& begin,
              const std::vector<uint32_t>& edges) {
    iterated_above_.assign(scc.count, 0);
    rounding_above_.assign(scc.count, 0);
    std::vector<uint32_t> iterated_before(scc.count, 0);
    // Components are numbered successors first: from the last, predecessors first.
    for (uint32_t i = scc.count; i-- > 0;) {
      const uint32_t size = component_begin[i + 1] - component_begin[i];
      const uint32_t first = classes[component_begin[i]];
      iterated_above_[i] = iterated_before[i] + (size > 1 ? 1 : 0);
      const uint32_t rounding =
          rounding_above_[i] + (size == 1 && !SolvedExactly(first) ? 1 : 0);
      for (uint32_t j = component_begin[i]; j < component_begin[i + 1]; ++j) {
        const uint32_t k = classes[j];
        for (uint32_t e = begin[k]; e < begin[k + 1]; ++e) {
          const uint32_t to = scc.of[edges[e]];
          if (to == i) continue;
          iterated_before[to] = std::max(iterated_before[to], iterated_above_[i]);
          rounding_above_[to] = std::max(rounding_above_[to], rounding);
        }
      }
    }
  }

  absl::Status Solve(const Components& scc, const std::vector<uint32_t>& begin,
                     const std::vector<uint32_t>& edges) {
    out_.components = scc.count;
    // The classes of each component, rows of one array in component order.
    std::vector<uint32_t> component_begin(scc.count + 1, 0);
    for (uint32_t k = 0; k < num_classes_; ++k) ++component_begin[scc.of[k] + 1];
    for (uint32_t i = 0; i < scc.count; ++i) component_begin[i + 1] += component_begin[i];
    std::vector<uint32_t> classes(num_classes_);
    std::vector<uint32_t> next(component_begin.begin(), component_begin.end() - 1);
    for (uint32_t k = 0; k < num_classes_; ++k) classes[next[scc.of[k]]++] = k;
    // Only iterated components spend the budget (an acyclic quotient has none).
    if (scc.count < num_classes_) Budget(scc, component_begin, classes, begin, edges);
    for (uint32_t i = 0; i < scc.count; ++i) {
      const uint32_t* first = classes.data() + component_begin[i];
      const uint32_t* last = classes.data() + component_begin[i + 1];
      if (last - first == 1) {
        SolveOne(*first);
      } else if (absl::Status s = Iterate(i, scc, first, last); !s.ok()) {
        return s;
      }
    }
    for (const StateIndex s : maybe_) {
      out_.lo[s] = lo_[cls_[s]];
      out_.hi[s] = hi_[cls_[s]];
    }
    return absl::OkStatus();
  }

  // Over class k's choices, with the mass into `self` left out: the largest
  // lower-bound quotient with its choice (the first of the largest, as before: among
  // choices of equal positive value any attains it, and the executors' actions stay
  // what they were; zeros are settled in ChooseStrategy) and the largest upper-bound
  // quotient.
  struct Best {
    Quotient lo;
    Quotient hi;
    ChoiceIndex choice = kNoChoice;
  };
  // `preferred` (or kNoChoice) wins a tie of the lower quotients.
  Best BestOf(uint32_t k, uint32_t self, ChoiceIndex preferred = kNoChoice) const {
    Best best;
    best.lo.value = -1;
    best.hi.value = -1;
    for (const ChoiceIndex* choice = ChoicesBegin(k); choice != ChoicesEnd(k); ++choice) {
      const Sums sum = Sum(*choice, self);
      const Quotient lo = Divide(sum.lo, sum.mass);
      const Quotient hi = Divide(sum.hi, sum.mass);
      // The lower bound is the chosen choice's quotient rounded down, so that the
      // choice attains it. Rounding is monotone, so rounding the largest upper
      // quotient up rounds the largest bound (an inexact one among equals: it moves).
      if (lo.value > best.lo.value ||
          (*choice == preferred && lo.value == best.lo.value &&
           RoundDown(lo) == RoundDown(best.lo))) {
        best.lo = lo;
        best.choice = *choice;
      }
      if (hi.value > best.hi.value || (hi.value == best.hi.value && !hi.exact)) {
        best.hi = hi;
      }
    }
    return best;
  }

  // A class alone in its component: v = max over choices of r / (1 - q), q the
  // choice's probability of staying in the class (below 1: staying for sure would be
  // an end component, collapsed), computed as r / (the mass that leaves). The greedy
  // choice (step 4) is the one of the best lower bound, known here already: the lower
  // bound is that choice's value rounded down, so the choice attains it.
  void SolveOne(uint32_t k) {
    // Ties go to the positive strategy's choice (SPI's, on the improvement MDP), so
    // that the max-probability executor differs from the qualitative one only where
    // it does better. Safe here: a class alone in its component and no end component
    // is one state whose choices' successors are solved, so any choice whose quotient
    // set the lower bound attains it.
    const ChoiceIndex preferred =
        end_component_[k] || ChoicesBegin(k) == ChoicesEnd(k)
            ? kNoChoice
            : PositiveChoice(m_.state_of_choice(*ChoicesBegin(k)));
    const Best best = BestOf(k, k, preferred);
    best_[k] = best.choice;
    lo_[k] = std::max(0.0, RoundDown(best.lo));
    hi_[k] = std::clamp(RoundUp(best.hi), lo_[k], 1.0);
  }

  // Interval iteration over one component: Gauss-Seidel sweeps of both bounds, each
  // update rounded outward, until every gap is within the component's share of the
  // budget above its successors' widths (Budget). A sweep that moves no bound would
  // repeat forever: the share is then below what double precision resolves, and the
  // solve says so instead of looping.
  absl::Status Iterate(uint32_t component, const Components& scc, const uint32_t* first,
                       const uint32_t* last) {
    ++out_.iterated_components;
    double inherited = 0;  // the widest successor outside the component
    for (const uint32_t* kp = first; kp != last; ++kp) {
      lo_[*kp] = 0;
      hi_[*kp] = 1;
      for (const ChoiceIndex* c = ChoicesBegin(*kp); c != ChoicesEnd(*kp); ++c) {
        for (size_t t = m_.transition_begin(*c); t < m_.transition_end(*c); ++t) {
          const StateIndex v = m_.successor(t);
          if (Exits(m_.state_of_choice(*c), v) || !Maybe(v)) continue;
          const uint32_t k = cls_[v];
          if (scc.of[k] != component) inherited = std::max(inherited, hi_[k] - lo_[k]);
        }
      }
    }
    const double left = q_.epsilon * kEpsilonShare -
                        kRoundingPerComponent * rounding_above_[component] - inherited;
    if (!(left > 0)) {
      return CannotCertify(
          q_.epsilon,
          absl::StrCat(rounding_above_[component],
                       " components that round lie on a chain above a component "
                       "that inherits a width of ",
                       inherited));
    }
    const double stop = inherited + left / iterated_above_[component];
    for (;;) {
      if (q_.should_stop && q_.should_stop()) {
        return absl::CancelledError(
            "cancelled while computing improvement probabilities");
      }
      ++out_.sweeps;
      double gap = 0;
      bool moved = false;
      for (const uint32_t* kp = first; kp != last; ++kp) {
        const uint32_t k = *kp;
        const Best best = BestOf(k, kNone);
        // Monotone: a bound only ever tightens, and the lower bound's choice is the
        // one that last raised it, which therefore attains it (step 4).
        if (const double lo = RoundDown(best.lo); lo > lo_[k]) {
          lo_[k] = lo;
          best_[k] = best.choice;
          moved = true;
        }
        if (const double hi = std::min(1.0, RoundUp(best.hi)); hi < hi_[k]) {
          hi_[k] = hi;
          moved = true;
        }
        gap = std::max(gap, hi_[k] - lo_[k]);
      }
      if (gap <= stop) break;
      if (!moved) {
        return CannotCertify(q_.epsilon,
                             absl::StrCat("a component of ", last - first,
                                          " states converges no further than ", gap,
                                          ", its share of the budget is ", stop));
      }
    }
    return absl::OkStatus();
  }

  // Where the positive strategy leads within the maybe states: the number of its
  // steps to a state outside them (a target, the almost-sure region, an exit) along
  // which each step has a positive probability. Breadth first backwards from those
  // states over the strategy's choices; only needed when an end component's lower
  // bound is 0 (rare), so computed then.
  void RankByPositiveStrategy() {
    rank_.assign(m_.num_states(), kNone);
    std::deque<StateIndex> queue;
    for (StateIndex s = 0; s < m_.num_states(); ++s) {
      if (!Maybe(s) && out_.lo[s] == 1.0) queue.push_back(s);
    }
    for (const StateIndex s : maybe_) {
      const ChoiceIndex c = PositiveChoice(s);
      for (size_t t = m_.transition_begin(c); t < m_.transition_end(c); ++t) {
        if (Exits(s, m_.successor(t)) && rank_[s] == kNone) {
          rank_[s] = 1;
          queue.push_back(s);
        }
      }
    }
    for (; !queue.empty(); queue.pop_front()) {
      const StateIndex v = queue.front();
      const uint32_t r = Maybe(v) ? rank_[v] : 0;
      for (const ChoiceIndex* c = pred_.begin(v); c != pred_.end(v); ++c) {
        const StateIndex w = m_.state_of_choice(*c);
        if (!Maybe(w) || rank_[w] != kNone || PositiveChoice(w) != *c) continue;
        rank_[w] = r + 1;
        queue.push_back(w);
      }
    }
  }

  // Class k's choice when its lower bound is 0 (any choice attains 0): the positive
  // strategy's, from the member closest to leaving along it, whose choice therefore
  // leaves the class and gets closer with positive probability.
  ChoiceIndex ZeroChoice(uint32_t k) {
    if (ChoicesBegin(k) == ChoicesEnd(k)) return kNoChoice;
    // A single state: its positive choice leaves (only end components stay).
    if (!end_component_[k]) return PositiveChoice(m_.state_of_choice(*ChoicesBegin(k)));
    if (rank_.empty()) RankByPositiveStrategy();
    ChoiceIndex best = kNoChoice;
    uint32_t best_rank = kNone;
    for (const ChoiceIndex* c = ChoicesBegin(k); c != ChoicesEnd(k); ++c) {
      const StateIndex s = m_.state_of_choice(*c);
      if (PositiveChoice(s) == *c && rank_[s] < best_rank) {
        best_rank = rank_[s];
        best = *c;
      }
    }
    return best;
  }

  // Step 4: greedy for the lower bounds in the quotient (the choice that set each
  // bound), the positive strategy where the bound is 0; inside an end component, the
  // members walk to the one that owns the chosen leaving choice.
  void ChooseStrategy() {
    for (uint32_t k = 0; k < num_classes_; ++k) {
      ChoiceIndex best = lo_[k] > 0 ? best_[k] : ZeroChoice(k);
      // (A positive strategy given by the caller that does not lead out: any choice
      // attains a lower bound of 0.)
      if (best == kNoChoice) best = best_[k];
      if (best == kNoChoice && ChoicesBegin(k) != ChoicesEnd(k)) best = *ChoicesBegin(k);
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
  HugeVector<ChoiceIndex> best_;  // per class: the choice that set its lower bound
  ReachabilityResult computed_positive_;  // when the query brings none
  const ReachabilityResult* positive_ = nullptr;
  std::vector<uint32_t> iterated_above_;  // per component (Budget)
  std::vector<uint32_t> rounding_above_;
  HugeVector<uint32_t> rank_;  // per state, when needed (RankByPositiveStrategy)
};

}  // namespace

absl::StatusOr<MaxReachabilityResult> MaxReachability(mdp::GraphView m,
                                                      const Predecessors& pred,
                                                      const MaxReachabilityQuery& q) {
  if (q.target == nullptr || q.probability == nullptr) {
    return absl::InvalidArgumentError("MaxReachability needs a target and probabilities");
  }
  if (!(q.epsilon > 0 && q.epsilon < 1) || q.epsilon < 1e-10) {
    return absl::InvalidArgumentError(absl::StrCat(
        "epsilon must be in [1e-10, 1), not ", q.epsilon,
        " (below 1e-10 double precision leaves the bounds too little room)"));
  }
  MaxReachabilityResult out;
  Solver solver(m, pred, q, out);
  if (absl::Status s = solver.Run(); !s.ok()) return s;
  return out;
}

}  // namespace opportune::planning
