#include "core/planning/build_product.h"

#include <algorithm>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/planning/product_build/label_table.h"
#include "core/planning/product_build/pair_numbering.h"
#include "core/planning/product_build/product_arrays.h"
#include "core/planning/product_build/reachability_sweep.h"
#include "core/planning/product_build/step_table.h"
#include "core/util/parallel_for.h"

namespace opportune::planning {
namespace {

using product_build::LabelTable;
using product_build::PairNumbering;
using product_build::ReachablePairs;
using product_build::StepTable;

// Maps model labels to automaton labels by proposition name.
absl::StatusOr<std::vector<int>> PropositionMap(const mdp::Mdp& model,
                                                const std::vector<std::string>& props) {
  std::vector<int> model_bit;
  for (const std::string& p : props) {
    const int i = model.proposition_index(p);
    if (i < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("the specification uses proposition `", p,
                       "`, which the model does not declare"));
    }
    model_bit.push_back(i);
  }
  return model_bit;
}

absl::StatusOr<Product> Build(const mdp::Mdp& model, const std::vector<int>& model_bit,
                              uint32_t initial, StepTable::Step step,
                              const ProductOptions& options) {
  const int threads = ResolveThreads(options.threads);
  const LabelTable labels(model, model_bit, threads);
  StepTable table(labels, step);
  absl::StatusOr<ReachablePairs> reachable =
      product_build::FindReachablePairs(model, labels, initial, table, options, threads);
  if (!reachable.ok()) return reachable.status();
  Product p;
  absl::StatusOr<PairNumbering> numbering = product_build::NumberPairs(
      model, reachable->pairs, reachable->count, table, threads, p);
  if (!numbering.ok()) return numbering.status();
  if (absl::Status written = product_build::WriteProductArrays(
          model, labels, table, *reachable, *numbering, options, threads, p);
      !written.ok()) {
    return written;
  }
  p.automaton_label.resize(model.num_states());
  for (mdp::StateIndex s = 0; s < model.num_states(); ++s) {
    p.automaton_label[s] = labels.AutomatonLabel(labels.OfState(s));
  }
  return p;
}

}  // namespace

mdp::StateIndex Product::Find(mdp::StateIndex s, uint32_t q) const {
  const auto block = std::lower_bound(
      blocks.begin(), blocks.end(), q,
      [](const AutomatonBlock& b, uint32_t x) { return b.automaton_state < x; });
  if (block == blocks.end() || block->automaton_state != q) return kNoProductState;
  const auto first = model_state.begin() + block->first;
  const auto last = block + 1 != blocks.end() ? model_state.begin() + (block + 1)->first
                                              : model_state.end();
  const auto it = std::lower_bound(first, last, s);
  return it != last && *it == s ? static_cast<mdp::StateIndex>(it - model_state.begin())
                                : kNoProductState;
}

absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model, const automata::Dfa& dfa,
                                     const ProductOptions& options) {
  absl::StatusOr<std::vector<int>> map = PropositionMap(model, dfa.propositions());
  if (!map.ok()) return map.status();
  return Build(
      model, *map, dfa.initial(),
      [&](uint32_t q, uint64_t label) { return dfa.Successor(q, label); }, options);
}

absl::StatusOr<Product> BuildProduct(const mdp::Mdp& model,
                                     const preferences::PreferenceAutomaton& automaton,
                                     const ProductOptions& options) {
  absl::StatusOr<std::vector<int>> map = PropositionMap(model, automaton.propositions());
  if (!map.ok()) return map.status();
  return Build(
      model, *map, preferences::PreferenceAutomaton::initial(),
      [&](uint32_t q, uint64_t label) { return automaton.Step(q, label); }, options);
}

}  // namespace opportune::planning
