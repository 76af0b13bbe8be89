#include "core/planning/product_build/pair_numbering.h"

#include <algorithm>
#include <limits>

#include "absl/strings/str_cat.h"
#include "core/util/parallel_for.h"

namespace opportune::planning::product_build {
namespace {

struct BlockSize {  // of a local automaton state: its pairs, choices and transitions
  size_t pairs = 0;
  size_t choices = 0;
  size_t transitions = 0;
};

}  // namespace

absl::StatusOr<PairNumbering> NumberPairs(const mdp::Mdp& model, const PairSet& pairs,
                                          size_t count, const StepTable& table,
                                          int threads, Product& p) {
  const size_t n = model.num_states();
  const size_t width = table.width();
  PairNumbering out;
  out.pair_begin.assign(n + 1, 0);
  const auto slices = static_cast<size_t>(threads);
  std::vector<mdp::StateIndex> slice_begin;
  for (size_t i = 0; i <= slices; ++i) {
    slice_begin.push_back(static_cast<mdp::StateIndex>(n * i / slices));
  }
  auto choices_of = [&](mdp::StateIndex s) {
    return model.choice_end(s) - model.choice_begin(s);
  };
  auto transitions_of = [&](mdp::StateIndex s) {
    return model.transition_begin(model.choice_end(s)) -
           model.transition_begin(model.choice_begin(s));
  };
  // Per slice and local automaton state: first the sizes, then where the next goes.
  std::vector<std::vector<BlockSize>> next_in(slices, std::vector<BlockSize>(width));
  std::vector<size_t> slice_pairs(slices + 1, 0);
  ParallelFor(slices, threads, [&](size_t i) {
    std::vector<BlockSize>& size = next_in[i];
    uint32_t before = 0;  // the slice's pairs before s
    for (mdp::StateIndex s = slice_begin[i]; s < slice_begin[i + 1]; ++s) {
      out.pair_begin[s] = before;
      before += pairs.CountOf(s);
      const size_t choices = choices_of(s);
      const size_t transitions = transitions_of(s);
      pairs.ForEachOf(s, [&](uint32_t q) {
        ++size[q].pairs;
        size[q].choices += choices;
        size[q].transitions += transitions;
      });
    }
    slice_pairs[i + 1] = before;
  });
  for (size_t i = 0; i < slices; ++i) slice_pairs[i + 1] += slice_pairs[i];
  // Blocks in increasing automaton state, so that Product::Find is two binary searches.
  std::vector<uint32_t> by_automaton_state(width);
  for (uint32_t q = 0; q < width; ++q) by_automaton_state[q] = q;
  std::sort(by_automaton_state.begin(), by_automaton_state.end(),
            [&](uint32_t a, uint32_t b) { return table.Global(a) < table.Global(b); });
  BlockSize total;
  for (const uint32_t q : by_automaton_state) {
    if (std::any_of(next_in.begin(), next_in.end(),
                    [&](const std::vector<BlockSize>& c) { return c[q].pairs > 0; })) {
      p.blocks.push_back({table.Global(q), static_cast<mdp::StateIndex>(total.pairs)});
      out.local_of_block.push_back(q);
    }
    for (std::vector<BlockSize>& slice : next_in) {
      const BlockSize size = slice[q];
      slice[q] = total;
      total.pairs += size.pairs;
      total.choices += size.choices;
      total.transitions += size.transitions;
    }
  }
  if (total.transitions >= std::numeric_limits<uint32_t>::max() ||
      total.choices >= std::numeric_limits<uint32_t>::max()) {
    return absl::ResourceExhaustedError(
        absl::StrCat("the product has ", total.transitions, " transitions and ",
                     total.choices, " choices (at most 2^32 - 1 each)"));
  }
  out.num_choices = total.choices;
  out.num_transitions = total.transitions;
  // Each pair's number, and where its choices and transitions begin.
  out.number.resize(count);
  out.first_transition.resize(count);
  p.model_state.resize(count);
  p.choice_begin.resize(count + 1);
  ParallelFor(slices, threads, [&](size_t i) {
    std::vector<BlockSize>& next = next_in[i];
    for (mdp::StateIndex s = slice_begin[i]; s < slice_begin[i + 1]; ++s) {
      size_t k = out.pair_begin[s] + slice_pairs[i];
      out.pair_begin[s] = static_cast<uint32_t>(k);
      const size_t choices = choices_of(s);
      const size_t transitions = transitions_of(s);
      pairs.ForEachOf(s, [&](uint32_t q) {
        BlockSize& at = next[q];
        const auto v = static_cast<mdp::StateIndex>(at.pairs++);
        out.number[k++] = v;
        p.model_state[v] = s;
        p.choice_begin[v] = static_cast<mdp::ChoiceIndex>(at.choices);
        out.first_transition[v] = static_cast<uint32_t>(at.transitions);
        at.choices += choices;
        at.transitions += transitions;
      });
    }
  });
  out.pair_begin[n] = static_cast<uint32_t>(count);
  return out;
}

}  // namespace opportune::planning::product_build
