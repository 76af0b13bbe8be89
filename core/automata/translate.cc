#include "core/automata/translate.h"

#include <algorithm>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/automata/minimize.h"
#include "core/automata/residual_automaton.h"
#include "core/logic/implication.h"
#include "core/logic/scltl.h"
#include "core/util/bounded_text.h"

namespace opportune::automata {
namespace {

using logic::Formula;
using logic::Op;
using Ref = BddManager::Ref;

class ResidualBuilder {
 public:
  ResidualBuilder(const logic::FormulaStore& store, Formula root,
                  const TranslateOptions& options)
      : store_(store), root_(root), options_(options) {}

  absl::StatusOr<ResidualAutomaton> Run() {
    CollectAtoms(root_);
    const int num_props = static_cast<int>(store_.propositions().size());
    out_.num_props = num_props;
    out_.bdd = std::make_unique<BddManager>(num_props + static_cast<int>(atoms_.size()),
                                            options_.max_bdd_nodes);
    bdd_ = out_.bdd.get();
    bdd_->set_should_stop(options_.should_stop);
    BuildImplicationConstraint();
    step_of_atom_.reserve(atoms_.size());
    for (Formula atom : atoms_) {
      absl::StatusOr<Ref> step = StepOf(atom);
      if (!step.ok()) return step.status();
      step_of_atom_.push_back(*step);
    }
    const Ref initial = AtomVar(root_);
    if (absl::Status s = Explore(initial); !s.ok()) return s;
    MarkValidResiduals();
    return std::move(out_);
  }

  size_t atoms() const { return atoms_.size(); }
  size_t implications() const { return implications_; }

 private:
  // Atoms: the formula itself, the operand of every X, and every F and U subformula:
  // exactly the subformulas that progression can carry into the next step.
  void CollectAtoms(Formula f) {
    std::vector<bool> seen(store_.size(), false);
    std::vector<Formula> stack{f};
    AddAtom(f, /*recurring=*/false);
    while (!stack.empty()) {
      Formula g = stack.back();
      stack.pop_back();
      if (seen[g->id()]) continue;
      seen[g->id()] = true;
      if (g->op() == Op::kNext) AddAtom(g->left(), true);
      if (g->op() == Op::kEventually || g->op() == Op::kUntil) AddAtom(g, true);
      if (g->right() != nullptr) stack.push_back(g->right());
      if (g->left() != nullptr) stack.push_back(g->left());
    }
  }
  // `recurring`: the atom can occur in residuals after the first step (X operands, F
  // and U subformulas). The formula itself is an atom only to name the initial state,
  // unless it recurs too.
  void AddAtom(Formula f, bool recurring) {
    if (f->op() == Op::kTrue || f->op() == Op::kFalse) return;
    auto [it, inserted] =
        atom_index_.try_emplace(f->id(), static_cast<int>(atoms_.size()));
    if (inserted) {
      atoms_.push_back(f);
      recurring_.push_back(recurring);
    }
    if (recurring) recurring_[it->second] = true;
  }

  // "f holds from the next position on", as a function modulo K.
  Ref AtomVar(Formula f) {
    if (f->op() == Op::kTrue) return k_;
    if (f->op() == Op::kFalse) return BddManager::kFalse;
    return bdd_->And(bdd_->Var(out_.num_props + atom_index_.at(f->id())), k_);
  }

  // K: the conjunction of (atom_i -> atom_j) over the implications between atoms that
  // syntactic rules prove. Every word satisfies K at every position, so two residuals
  // f, g with f & K == g & K are equivalent; every function is kept in the canonical
  // form f & K, which makes them one BDD node. Without it p1 U (p2 U ... U pn) has
  // 2^(n-1) distinct residuals (and step BDDs as large) that only minimization could
  // merge. The pairs checked are bounded, so K stays cheap on huge formulas. Atoms that
  // never recur stay out of K: every residual carries K, so a constraint on the initial
  // state's atom would make every step compose that atom's (large) progression.
  void BuildImplicationConstraint() {
    constexpr size_t kMaxAtomsForImplications = 512;
    logic::ImplicationOracle oracle;
    const size_t n = std::min(atoms_.size(), kMaxAtomsForImplications);
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = 0; j < n; ++j) {
        if (i == j || !recurring_[i] || !recurring_[j]) continue;
        if (!oracle.Implies(atoms_[i], atoms_[j])) continue;
        const Ref vi = bdd_->Var(out_.num_props + static_cast<int>(i));
        const Ref vj = bdd_->Var(out_.num_props + static_cast<int>(j));
        k_ = bdd_->And(k_, bdd_->Or(bdd_->Not(vi), vj));
        ++implications_;
      }
    }
  }

  // The progression of f by the current letter: a BDD over the letter's propositions
  // and the atoms (standing for "this atom holds from the next position on"), modulo
  // K. And and Or of functions of the form g & K keep that form.
  absl::StatusOr<Ref> StepOf(Formula f) {
    auto it = step_memo_.find(f->id());
    if (it != step_memo_.end()) return it->second;
    Ref r = BddManager::kFalse;
    switch (f->op()) {
      case Op::kFalse:
        r = BddManager::kFalse;
        break;
      case Op::kTrue:
        r = k_;
        break;
      case Op::kProp:
        r = bdd_->And(bdd_->Var(f->prop()), k_);
        break;
      case Op::kNotProp:
        r = bdd_->And(bdd_->Not(bdd_->Var(f->prop())), k_);
        break;
      case Op::kAnd:
      case Op::kOr: {
        absl::StatusOr<Ref> a = StepOf(f->left());
        if (!a.ok()) return a;
        absl::StatusOr<Ref> b = StepOf(f->right());
        if (!b.ok()) return b;
        r = f->op() == Op::kAnd ? bdd_->And(*a, *b) : bdd_->Or(*a, *b);
        break;
      }
      case Op::kNext:
        r = AtomVar(f->left());
        break;
      case Op::kEventually: {  // F a = a | X F a
        absl::StatusOr<Ref> a = StepOf(f->left());
        if (!a.ok()) return a;
        r = bdd_->Or(*a, AtomVar(f));
        break;
      }
      case Op::kUntil: {  // a U b = b | (a & X(a U b))
        absl::StatusOr<Ref> a = StepOf(f->left());
        if (!a.ok()) return a;
        absl::StatusOr<Ref> b = StepOf(f->right());
        if (!b.ok()) return b;
        r = bdd_->Or(*b, bdd_->And(*a, AtomVar(f)));
        break;
      }
      case Op::kAlways:
      case Op::kRelease:
        return absl::InvalidArgumentError(
            absl::StrCat("`", store_.ToString(f),
                         "` is not syntactically co-safe (G and R are not scLTL)"));
    }
    step_memo_.emplace(f->id(), r);
    return r;
  }

  // The step BDD of a residual: each atom replaced by its progression (vector compose).
  Ref Compose(Ref r) {
    if (r == BddManager::kTrue) return k_;
    if (r == BddManager::kFalse) return r;
    auto it = compose_memo_.find(r);
    if (it != compose_memo_.end()) return it->second;
    const Ref atom_step = step_of_atom_[bdd_->VarOf(r) - out_.num_props];
    const Ref high = Compose(bdd_->High(r));
    const Ref low = Compose(bdd_->Low(r));
    const Ref result = bdd_->Ite(atom_step, high, low);
    compose_memo_.emplace(r, result);
    return result;
  }

  StateId AddState(Ref residual) {
    if (out_.state_of_node.size() <= residual) {
      out_.state_of_node.resize(bdd_->node_count() * 2, kNoState);
    }
    StateId& slot = out_.state_of_node[residual];
    if (slot == kNoState) {
      slot = static_cast<StateId>(residuals_.size());
      residuals_.push_back(residual);
    }
    return slot;
  }

  absl::Status Exhausted(absl::string_view what, size_t limit) const {
    return absl::ResourceExhaustedError(
        absl::StrCat("the automaton of `", QuoteExcerpt(store_.ToString(root_), 200),
                     "` needs more than ", limit, " ", what, " (", residuals_.size(),
                     " states found so far); raise the limit or simplify the "
                     "formula"));
  }

  // Breadth-first over residuals; records each state's step BDD and its distinct
  // successors.
  absl::Status Explore(Ref initial) {
    out_.initial = AddState(initial);
    std::vector<uint32_t> visit_stamp;
    std::vector<Ref> stack;
    for (StateId q = 0; q < residuals_.size(); ++q) {
      if (options_.should_stop && (q & 255) == 0 && options_.should_stop()) {
        return absl::CancelledError("translation cancelled");
      }
      const Ref t = Compose(residuals_[q]);
      if (bdd_->stopped()) return absl::CancelledError("translation cancelled");
      if (bdd_->exhausted()) return Exhausted("BDD nodes", options_.max_bdd_nodes);
      out_.step.push_back(t);
      visit_stamp.resize(bdd_->node_count(), 0);
      succ_begin_.push_back(static_cast<uint32_t>(succ_.size()));
      stack.assign(1, t);
      while (!stack.empty()) {
        const Ref n = stack.back();
        stack.pop_back();
        if (visit_stamp[n] == q + 1) continue;
        visit_stamp[n] = q + 1;
        if (out_.IsFrontier(n)) {
          succ_.push_back(AddState(n));
          continue;
        }
        stack.push_back(bdd_->High(n));
        stack.push_back(bdd_->Low(n));
      }
      if (residuals_.size() > options_.max_states) {
        return Exhausted("states", options_.max_states);
      }
    }
    succ_begin_.push_back(static_cast<uint32_t>(succ_.size()));
    out_.state_of_node.resize(bdd_->node_count(), kNoState);
    return absl::OkStatus();
  }

  // Least fixed point: valid = {true} plus every state all of whose successors are
  // valid. Counts of not-yet-valid successors and predecessor lists make it linear.
  void MarkValidResiduals() {
    const size_t n = residuals_.size();
    out_.accepting.assign(n, false);
    std::vector<uint32_t> pending(n);
    std::vector<uint32_t> pred_begin(n + 1, 0);
    for (StateId q = 0; q < n; ++q) {
      pending[q] = succ_begin_[q + 1] - succ_begin_[q];
      for (uint32_t i = succ_begin_[q]; i < succ_begin_[q + 1]; ++i)
        ++pred_begin[succ_[i] + 1];
    }
    for (size_t q = 0; q < n; ++q) pred_begin[q + 1] += pred_begin[q];
    std::vector<StateId> preds(succ_.size());
    std::vector<uint32_t> fill(pred_begin.begin(), pred_begin.end() - 1);
    for (StateId q = 0; q < n; ++q) {
      for (uint32_t i = succ_begin_[q]; i < succ_begin_[q + 1]; ++i)
        preds[fill[succ_[i]]++] = q;
    }
    std::vector<StateId> worklist;
    // The residual `true` is K in canonical form.
    if (k_ < out_.state_of_node.size() && out_.state_of_node[k_] != kNoState) {
      const StateId t = out_.state_of_node[k_];
      out_.accepting[t] = true;
      worklist.push_back(t);
    }
    while (!worklist.empty()) {
      const StateId s = worklist.back();
      worklist.pop_back();
      for (uint32_t i = pred_begin[s]; i < pred_begin[s + 1]; ++i) {
        const StateId p = preds[i];
        if (out_.accepting[p]) continue;
        if (--pending[p] == 0) {
          out_.accepting[p] = true;
          worklist.push_back(p);
        }
      }
    }
  }

  const logic::FormulaStore& store_;
  Formula root_;
  const TranslateOptions& options_;
  ResidualAutomaton out_;
  BddManager* bdd_ = nullptr;
  Ref k_ = BddManager::kTrue;
  size_t implications_ = 0;
  std::vector<Formula> atoms_;
  std::vector<bool> recurring_;
  absl::flat_hash_map<uint32_t, int> atom_index_;
  std::vector<Ref> step_of_atom_;
  absl::flat_hash_map<uint32_t, Ref> step_memo_;
  absl::flat_hash_map<Ref, Ref> compose_memo_;
  std::vector<Ref> residuals_;
  std::vector<uint32_t> succ_begin_;
  std::vector<StateId> succ_;
};

}  // namespace

namespace {
absl::StatusOr<Dfa> TranslateWithinLimits(const logic::FormulaStore& store,
                                          logic::Formula formula,
                                          const TranslateOptions& options);
}  // namespace

absl::StatusOr<Dfa> TranslateToDfa(const logic::FormulaStore& store,
                                   logic::Formula formula,
                                   const TranslateOptions& options) {
  // The node and state limits bound memory in the usual case; a machine with less
  // free memory than they allow still gets the documented RESOURCE_EXHAUSTED.
  try {
    return TranslateWithinLimits(store, formula, options);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "the automaton of `", QuoteExcerpt(store.ToString(formula), 200),
        "` does not fit in memory; lower the limits or simplify the formula"));
  }
}

namespace {
absl::StatusOr<Dfa> TranslateWithinLimits(const logic::FormulaStore& store,
                                          logic::Formula formula,
                                          const TranslateOptions& options) {
  const absl::Time start = absl::Now();
  ResidualBuilder builder(store, formula, options);
  absl::StatusOr<ResidualAutomaton> residuals = builder.Run();
  if (!residuals.ok()) return residuals.status();
  const absl::Time explored = absl::Now();
  size_t rounds = 0;
  absl::StatusOr<Dfa> dfa = MinimizeResiduals(*residuals, store.ToString(formula),
                                              store.propositions(), options, &rounds);
  if (options.stats != nullptr) {
    TranslationStats& stats = *options.stats;
    stats.atoms = builder.atoms();
    stats.implications = builder.implications();
    stats.residual_states = residuals->step.size();
    stats.bdd_nodes = residuals->bdd->node_count();
    stats.refinement_rounds = rounds;
    stats.explore_seconds = absl::ToDoubleSeconds(explored - start);
    stats.minimize_seconds = absl::ToDoubleSeconds(absl::Now() - explored);
  }
  return dfa;
}
}  // namespace

absl::StatusOr<Dfa> TranslateScLtl(absl::string_view text,
                                   const TranslateOptions& options) {
  logic::FormulaStore store;
  absl::StatusOr<logic::Formula> formula = logic::ParseScLtl(text, store);
  if (!formula.ok()) return formula.status();
  return TranslateToDfa(store, *formula, options);
}

}  // namespace opportune::automata
