#include "core/planning/product_build/product_arrays.h"

#include <algorithm>
#include <atomic>
#include <vector>

#include "core/planning/product_build/stop_poll.h"
#include "core/util/parallel_for.h"

namespace opportune::planning::product_build {
namespace {

// Per product state, in runs of whole bit words: its automaton state, and whether
// only its own block enters it.
void WriteBlockMembership(const LabelTable& labels, const StepTable& table,
                          const PairNumbering& numbering, int threads, Product& p) {
  const size_t count = p.model_state.size();
  const size_t width = table.width();
  const std::vector<uint8_t> entered_from_elsewhere = table.EnteredFromElsewhere();
  p.automaton_state.resize(count);
  p.own_block_predecessors = Bitset(count);
  const size_t run = (count / size_t(threads) + 64) / 64 * 64;
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    const size_t end = std::min(count, (i + 1) * run);
    size_t block = 0;
    for (size_t v = i * run; v < end; ++v) {
      while (block + 1 < p.blocks.size() && v >= p.blocks[block + 1].first) ++block;
      const uint32_t q = numbering.local_of_block[block];
      p.automaton_state[v] = p.blocks[block].automaton_state;
      if (entered_from_elsewhere[size_t{labels.OfState(p.model_state[v])} * width + q] ==
          0) {
        p.own_block_predecessors.Set(v);
      }
    }
  });
}

}  // namespace

absl::Status WriteProductArrays(const mdp::Mdp& model, const LabelTable& labels,
                                const StepTable& table, const ReachablePairs& reachable,
                                const PairNumbering& numbering,
                                const ProductOptions& options, int threads, Product& p) {
  WriteBlockMembership(labels, table, numbering, threads, p);
  const PairSet& pairs = reachable.pairs;
  const size_t count = reachable.count;
  const size_t width = table.width();
  const std::vector<uint32_t> flat = table.Flatten();  // every entry read here is filled
  p.transition_begin.resize(numbering.num_choices + 1);
  p.successor.resize(numbering.num_transitions);
  p.state_of_choice.resize(numbering.num_choices);
  const HugeVector<uint32_t>& pair_begin = numbering.pair_begin;
  std::vector<mdp::StateIndex> written_begin;  // per thread: its run of model states
  for (int i = 0; i <= threads; ++i) {
    written_begin.push_back(static_cast<mdp::StateIndex>(
        std::lower_bound(pair_begin.begin(), pair_begin.end() - 1,
                         count * size_t(i) / size_t(threads)) -
        pair_begin.begin()));
  }
  written_begin.back() = static_cast<mdp::StateIndex>(model.num_states());
  std::atomic<bool> cancelled{false};
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    StopPoll poll(options.should_stop);  // only thread 0 polls
    struct Out {                         // a pair of the model state at hand
      const uint32_t* row;               // its column of the step table
      uint32_t first_transition;
    };
    std::vector<Out> outs;
    for (mdp::StateIndex s = written_begin[i]; s < written_begin[i + 1]; ++s) {
      if (i == 0 && poll.StopRequested()) cancelled = true;
      if (cancelled) return;
      outs.clear();
      uint32_t k = pair_begin[s];
      const size_t first = model.transition_begin(model.choice_begin(s));
      pairs.ForEachOf(s, [&](uint32_t q) {
        const mdp::StateIndex v = numbering.number[k++];
        auto c_out = p.choice_begin[v];
        const uint32_t t_out = numbering.first_transition[v];
        for (mdp::ChoiceIndex c = model.choice_begin(s); c < model.choice_end(s); ++c) {
          p.state_of_choice[c_out] = v;
          p.transition_begin[c_out++] =
              t_out + static_cast<uint32_t>(model.transition_begin(c) - first);
        }
        outs.push_back(Out{flat.data() + q, t_out});
      });
      // A transition at a time, its successor and label read once for all its pairs.
      const size_t end = model.transition_begin(model.choice_end(s));
      for (size_t t = first; t < end; ++t) {
        const mdp::StateIndex to = model.successor(t);
        const size_t label = size_t{labels.OfSuccessor(t)} * width;
        const auto offset = static_cast<uint32_t>(t - first);
        for (const Out& o : outs) {
          p.successor[o.first_transition + offset] =
              numbering.Of(pairs, to, o.row[label]);
        }
      }
    }
  });
  if (cancelled) return absl::CancelledError("cancelled while building the product");
  p.choice_begin[count] = static_cast<mdp::ChoiceIndex>(numbering.num_choices);
  p.transition_begin[numbering.num_choices] =
      static_cast<uint32_t>(numbering.num_transitions);
  for (const uint64_t key : reachable.starts) {
    p.initial_states.push_back(
        numbering.Of(pairs, PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key)));
  }
  return absl::OkStatus();
}

}  // namespace opportune::planning::product_build
