#include "core/planning/product.h"

#include <algorithm>
#include <atomic>
#include <barrier>
#include <bit>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "absl/base/attributes.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "core/util/parallel_for.h"
#include "core/util/prefetch.h"

namespace opportune::planning {
namespace {

constexpr uint32_t kUnknown = std::numeric_limits<uint32_t>::max();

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

// The reachable pairs, as bits: per model state a word for the first 64 automaton
// states (in discovery order; specifications rarely reach more), a hash set for the
// others. Each model state has one owner (a thread of the sweep), which alone adds its
// pairs; its hashed pairs go to that owner's own hash set.
class PairSet {
 public:
  PairSet(size_t model_states, size_t owners) : low_(model_states, 0), high_(owners) {}
  static uint64_t Key(mdp::StateIndex s, uint32_t q) { return (uint64_t{s} << 32) | q; }
  static mdp::StateIndex ModelStateOf(uint64_t key) {
    return static_cast<mdp::StateIndex>(key >> 32);
  }
  static uint32_t AutomatonStateOf(uint64_t key) {
    return static_cast<uint32_t>(key & 0xFFFFFFFFu);
  }

  // Whether (s, q) is new; adds it. Only s's owner may call it.
  bool Insert(mdp::StateIndex s, uint32_t q, size_t owner) {
    if (q < 64) {
      const uint64_t bit = uint64_t{1} << q;
      if ((low_[s] & bit) != 0) return false;
      low_[s] |= bit;
      return true;
    }
    return high_[owner].insert(Key(s, q)).second;
  }
  // Adds (s, q) for the q < 64 in `mask`; returns those that are new. Only s's owner
  // may call it.
  uint64_t InsertLow(mdp::StateIndex s, uint64_t mask) {
    const uint64_t fresh = mask & ~low_[s];
    low_[s] |= fresh;
    return fresh;
  }
  // Sorts the pairs beyond the first 64 automaton states, for Rank and ForEachOf.
  void Seal() {
    sorted_high_.clear();
    for (const absl::flat_hash_set<uint64_t>& set : high_) {
      sorted_high_.insert(sorted_high_.end(), set.begin(), set.end());
    }
    std::sort(sorted_high_.begin(), sorted_high_.end());
  }
  void Prefetch(mdp::StateIndex s) const { PrefetchForRead(&low_[s]); }
  // The first 64 automaton states paired with s, as bits.
  uint64_t Low(mdp::StateIndex s) const { return low_[s]; }
  uint32_t CountOf(mdp::StateIndex s) const {
    return static_cast<uint32_t>(std::popcount(low_[s])) +
           static_cast<uint32_t>(HighEnd(s) - HighBegin(s));
  }
  // The position of (s, q) among the pairs of s, which must contain it.
  uint32_t Rank(mdp::StateIndex s, uint32_t q) const {
    if (q < 64) {
      return static_cast<uint32_t>(std::popcount(low_[s] & ((uint64_t{1} << q) - 1)));
    }
    const auto it = std::lower_bound(HighBegin(s), HighEnd(s), Key(s, q));
    return static_cast<uint32_t>(std::popcount(low_[s])) +
           static_cast<uint32_t>(it - HighBegin(s));
  }
  // Calls f(q) for the automaton states paired with s, in rank order.
  template <typename F>
  void ForEachOf(mdp::StateIndex s, F f) const {
    for (uint64_t bits = low_[s]; bits != 0; bits &= bits - 1) {
      f(static_cast<uint32_t>(std::countr_zero(bits)));
    }
    for (auto it = HighBegin(s); it != HighEnd(s); ++it) {
      f(AutomatonStateOf(*it));
    }
  }

 private:
  std::vector<uint64_t>::const_iterator HighBegin(mdp::StateIndex s) const {
    if (sorted_high_.empty()) return sorted_high_.end();
    return std::lower_bound(sorted_high_.begin(), sorted_high_.end(), Key(s, 0));
  }
  std::vector<uint64_t>::const_iterator HighEnd(mdp::StateIndex s) const {
    if (sorted_high_.empty()) return sorted_high_.end();
    return std::lower_bound(sorted_high_.begin(), sorted_high_.end(), Key(s + 1, 0));
  }

  HugeVector<uint64_t> low_;
  std::vector<absl::flat_hash_set<uint64_t>> high_;  // per owner
  std::vector<uint64_t> sorted_high_;
};

template <typename Step>
absl::StatusOr<Product> Build(const mdp::Mdp& model, const std::vector<int>& model_bit,
                              uint32_t initial, Step step,
                              const ProductOptions& options) {
  Product p;
  p.automaton_label.resize(model.num_states());
  // Distinct model labels get dense ids.
  absl::flat_hash_map<mdp::Label, uint32_t> label_ids;
  std::vector<uint64_t> automaton_label;  // per label id
  HugeVector<uint32_t> label_of_state(model.num_states());
  for (mdp::StateIndex s = 0; s < model.num_states(); ++s) {
    // Neighbouring states mostly share their label (a gridworld cell's battery
    // levels), which saves most of the hash lookups.
    if (s > 0 && model.label(s) == model.label(s - 1)) {
      label_of_state[s] = label_of_state[s - 1];
      p.automaton_label[s] = p.automaton_label[s - 1];
      continue;
    }
    auto [it, inserted] =
        label_ids.try_emplace(model.label(s), static_cast<uint32_t>(label_ids.size()));
    if (inserted) {
      uint64_t l = 0;
      for (size_t i = 0; i < model_bit.size(); ++i) {
        if (((model.label(s) >> model_bit[i]) & 1) != 0) l |= uint64_t{1} << i;
      }
      automaton_label.push_back(l);
    }
    label_of_state[s] = it->second;
    p.automaton_label[s] = automaton_label[it->second];
  }
  // Automaton states reached get dense local ids in discovery order;
  // table[label id][local q] caches the automaton step, in local ids.
  std::vector<uint32_t> global_of_local;
  absl::flat_hash_map<uint32_t, uint32_t> local_of_global;
  auto local = [&](uint32_t q) {
    auto [it, inserted] =
        local_of_global.try_emplace(q, static_cast<uint32_t>(global_of_local.size()));
    if (inserted) global_of_local.push_back(q);
    return it->second;
  };
  std::vector<std::vector<uint32_t>> table(label_ids.size());
  // Per label id: the automaton states (< 64) known to stay put on it. Most model
  // states leave the automaton where it is (a gridworld's cells outside every
  // region), so most transitions carry a state's new pairs over as one word.
  std::vector<uint64_t> stays(label_ids.size(), 0);
  auto next = [&](uint32_t q, uint32_t label_id) {
    std::vector<uint32_t>& column = table[label_id];
    if (column.size() <= q) column.resize(q + 1, kUnknown);
    uint32_t& slot = column[q];
    if (slot == kUnknown) {
      slot = local(step(global_of_local[q], automaton_label[label_id]));
      if (slot == q && q < 64) stays[label_id] |= uint64_t{1} << q;
    }
    return slot;
  };
  // The label id of every model transition's successor, read in order with the
  // transitions: a product visits each model state several times, and this saves a
  // random read per product transition.
  const int threads = ResolveThreads(options.threads);
  WriteOnceVector<uint32_t> successor_label(model.num_transitions());
  const size_t label_slice = model.num_transitions() / size_t(threads) + 1;
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    const size_t end = std::min(model.num_transitions(), (i + 1) * label_slice);
    for (size_t t = i * label_slice; t < end; ++t) {
      successor_label[t] = label_of_state[model.successor(t)];
    }
  });
  auto stopped = [&](size_t count) {
    return (count & 0xFFFF) == 0 && options.should_stop && options.should_stop();
  };

  // Sweep 1: the reachable pairs, in rounds. Each round expands the new pairs of the
  // model states reached in the round before, in model-state order, so the model's
  // arrays are read nearly in order: a depth-first search would read them at random,
  // a cache miss per array and pair. A model state's new pairs are expanded together,
  // a transition at a time, and those whose automaton state stays put on the
  // successor's label go over as one word (docs/benchmarks.md, "The product build").
  // Pairs beyond the first 64 automaton states of a model state (rare) are
  // expanded one by one.
  //
  // Threads own ranges of model states (whole bit words, about equal numbers of
  // transitions), and only a pair's owner adds it, so no bit or word is written by two
  // threads and none needs an atomic operation. A thread hands the pairs it finds for
  // another owner over at the end of the round (they are expanded in the next round,
  // as its own are). The automaton steps that are not in the table yet are put off
  // to the end of the round too, where one thread takes them while the others wait:
  // the table is only read while threads expand.
  const size_t n = model.num_states();
  const int sweep_threads = std::max(1, std::min(threads, static_cast<int>(n / 64)));
  std::vector<mdp::StateIndex> owned_begin(size_t(sweep_threads) + 1, 0);
  owned_begin.back() = static_cast<mdp::StateIndex>(n);
  const size_t model_transitions = model.num_transitions();
  for (int i = 1; i < sweep_threads; ++i) {
    // The first state whose transitions begin at or past i / threads of them,
    // rounded down to a whole word of bits.
    size_t lo = owned_begin[size_t(i) - 1];
    size_t hi = n;
    const size_t goal = model_transitions * size_t(i) / size_t(sweep_threads);
    while (lo < hi) {
      const size_t mid = (lo + hi) / 2;
      if (model.transition_begin(model.choice_begin(mdp::StateIndex(mid))) < goal) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    owned_begin[size_t(i)] =
        std::max(owned_begin[size_t(i) - 1], static_cast<mdp::StateIndex>(lo / 64 * 64));
  }
  auto owner_of = [&](mdp::StateIndex s) {
    size_t i = 0;
    while (s >= owned_begin[i + 1]) ++i;
    return i;
  };
  PairSet pairs(n, size_t(sweep_threads));
  HugeVector<uint64_t> expanded(n, 0);  // per model state: its pairs expanded so far
  Bitset queued(n);                     // model states with pairs to expand
  struct Miss {  // a transition whose automaton step is not in the table yet
    mdp::StateIndex to;
    uint32_t q;
    uint32_t label;
  };
  struct Worker {
    HugeVector<mdp::StateIndex> frontier;
    HugeVector<mdp::StateIndex> next_frontier;
    std::vector<uint64_t> high_work;
    std::vector<std::vector<uint64_t>> outbox;  // per owner: pairs found for it
    std::vector<Miss> misses;
    std::vector<uint64_t> resolved;  // own pairs found through the misses
    size_t pairs = 0;                // pairs added
  };
  std::vector<Worker> workers(static_cast<size_t>(sweep_threads));
  for (Worker& w : workers) w.outbox.resize(size_t(sweep_threads));
  // The hot paths, per product transition, are forced inline: GCC does not inline them
  // into a round that is called from two places.
  // Queues model state s, which has new pairs, for the next round.
  auto enqueue = [&](Worker& w, mdp::StateIndex s) ABSL_ATTRIBUTE_ALWAYS_INLINE {
    if (!queued.Test(s)) {
      queued.Set(s);
      w.next_frontier.push_back(s);
    }
  };
  // Adds (s, q), owned by worker i.
  auto reach = [&](size_t i, mdp::StateIndex s, uint32_t q) ABSL_ATTRIBUTE_ALWAYS_INLINE {
    Worker& w = workers[i];
    if (!pairs.Insert(s, q, i)) return;
    ++w.pairs;
    if (q >= 64) {
      w.high_work.push_back(PairSet::Key(s, q));
    } else {
      enqueue(w, s);
    }
  };
  // The successor's pair through transition t from (its state, q), as the step table
  // says, or a miss to take at the round's end.
  auto step_one = [&](size_t i, size_t t, uint32_t q) ABSL_ATTRIBUTE_ALWAYS_INLINE {
    Worker& w = workers[i];
    const mdp::StateIndex to = model.successor(t);
    const uint32_t label = successor_label[t];
    const std::vector<uint32_t>& column = table[label];
    if (q >= column.size() || column[q] == kUnknown) {
      w.misses.push_back(Miss{to, q, label});
    } else if (to >= owned_begin[i] && to < owned_begin[i + 1]) {
      reach(i, to, column[q]);
    } else {
      w.outbox[owner_of(to)].push_back(PairSet::Key(to, column[q]));
    }
  };
  // The pairs beyond the first 64 automaton states are expanded one by one.
  auto expand = [&](size_t i, mdp::StateIndex s,
                    uint32_t q) ABSL_ATTRIBUTE_ALWAYS_INLINE {
    const size_t end = model.transition_begin(model.choice_end(s));
    for (size_t t = model.transition_begin(model.choice_begin(s)); t < end; ++t) {
      step_one(i, t, q);
    }
  };
  // The new pairs (s, q) for the q < 64 in `fresh`, all at once: per transition, the
  // automaton states that stay put on its successor's label go over as one word, the
  // others one by one.
  auto expand_low = [&](size_t i, mdp::StateIndex s,
                        uint64_t fresh) ABSL_ATTRIBUTE_ALWAYS_INLINE {
    Worker& w = workers[i];
    const mdp::StateIndex lo = owned_begin[i];
    const mdp::StateIndex hi = owned_begin[i + 1];
    const size_t end = model.transition_begin(model.choice_end(s));
    for (size_t t = model.transition_begin(model.choice_begin(s)); t < end; ++t) {
      const uint64_t stay = fresh & stays[successor_label[t]];
      if (stay != 0) {
        const mdp::StateIndex to = model.successor(t);
        if (to >= lo && to < hi) {
          const uint64_t added = pairs.InsertLow(to, stay);
          if (added != 0) {
            w.pairs += static_cast<size_t>(std::popcount(added));
            enqueue(w, to);
          }
        } else {
          std::vector<uint64_t>& out = w.outbox[owner_of(to)];
          for (uint64_t bits = stay; bits != 0; bits &= bits - 1) {
            out.push_back(
                PairSet::Key(to, static_cast<uint32_t>(std::countr_zero(bits))));
          }
        }
      }
      for (uint64_t bits = fresh & ~stay; bits != 0; bits &= bits - 1) {
        step_one(i, t, static_cast<uint32_t>(std::countr_zero(bits)));
      }
    }
  };
  // A round's frontier says which model states come next: their rows are fetched
  // ahead (choices 12 states ahead, transitions 8, successors 4, the successors' pair
  // bits 2), so that the cache misses of a round overlap (the battery gridworlds'
  // rounds are a battery level each: states far apart).
  const mdp::GraphView g = model;
  auto prefetch_ahead = [&](const HugeVector<mdp::StateIndex>& frontier, size_t i) {
    const size_t size = frontier.size();
    if (i + 12 < size) {
      g.PrefetchChoiceBegin(frontier[i + 12]);
      PrefetchForRead(&expanded[frontier[i + 12]]);
      pairs.Prefetch(frontier[i + 12]);
    }
    if (i + 8 < size) g.PrefetchTransitionBegin(g.choice_begin(frontier[i + 8]));
    if (i + 4 < size) {
      const size_t t = g.transition_begin(g.choice_begin(frontier[i + 4]));
      g.PrefetchSuccessor(t);
      PrefetchForRead(&successor_label[t]);
    }
    if (i + 2 < size) {
      const mdp::StateIndex s = frontier[i + 2];
      const size_t end = g.transition_begin(g.choice_end(s));
      for (size_t t = g.transition_begin(g.choice_begin(s)); t < end; ++t) {
        pairs.Prefetch(g.successor(t));
      }
    }
  };
  std::vector<uint64_t> initial_pairs;
  for (mdp::StateIndex s0 :
       options.starts.empty() ? model.initial_states() : options.starts) {
    if (s0 >= n) {
      return absl::InvalidArgumentError(absl::StrCat(
          "start state ", s0, " is out of range (the model has ", n, " states)"));
    }
    // Not through the table: its entries are the steps of product transitions only.
    const uint32_t q0 = local(step(initial, automaton_label[label_of_state[s0]]));
    const size_t i = owner_of(s0);
    const size_t before = workers[i].pairs;
    reach(i, s0, q0);
    if (workers[i].pairs != before) initial_pairs.push_back(PairSet::Key(s0, q0));
  }
  const absl::Status too_many = absl::ResourceExhaustedError(
      absl::StrCat("the product has more than ", options.max_states, " states"));
  // Between the threads' rounds, on one thread: the misses' steps, and whether to go on.
  enum class Stop { kNo, kTooMany, kCancelled };
  std::atomic<Stop> stop{Stop::kNo};
  size_t pairs_before_round = 0;
  bool finished = false;
  bool serial = false;  // the next round is small: one thread does it all
  size_t polled_visits = 0;
  auto take_misses = [&]() noexcept {
    for (Worker& w : workers) {
      for (const Miss& m : w.misses) {
        workers[owner_of(m.to)].resolved.push_back(
            PairSet::Key(m.to, next(m.q, m.label)));
      }
      w.misses.clear();
    }
  };
  // After a round: the pairs so far, and whether the next round is small or none.
  // Only barriers' completions write `finished` and `serial`, which the threads read
  // between barriers; a serial stretch keeps its own.
  struct Next {
    bool finished;
    bool serial;
  };
  auto next_round = [&]() {
    size_t total = 0;
    size_t pending = 0;  // model states and hashed pairs to expand
    for (const Worker& w : workers) {
      total += w.pairs;
      pending += w.next_frontier.size() + w.high_work.size();
    }
    pairs_before_round = total;
    if (total > options.max_states) stop = Stop::kTooMany;
    return Next{pending == 0 || stop != Stop::kNo, pending < options.min_parallel_round};
  };
  auto end_round = [&]() noexcept {
    const Next next = next_round();
    finished = next.finished;
    serial = next.serial;
  };
  // A round: worker i expands its pairs (hashed pairs first, then its frontier in
  // model-state order), then takes the pairs handed over to it.
  auto expand_round = [&](size_t i) {
    Worker& w = workers[i];
    const size_t mine_before = w.pairs;
    while (!w.high_work.empty() && stop == Stop::kNo) {
      const uint64_t key = w.high_work.back();
      w.high_work.pop_back();
      expand(i, PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key));
    }
    w.frontier.swap(w.next_frontier);
    w.next_frontier.clear();
    // Scanning the bits costs a word per 64 states, sorting a few comparisons per
    // entry.
    const size_t owned = owned_begin[i + 1] - owned_begin[i];
    if (w.frontier.size() * 1024 > owned) {
      w.frontier.clear();
      queued.ForEachInRange(owned_begin[i], owned_begin[i + 1],
                            [&](size_t s) { w.frontier.push_back(mdp::StateIndex(s)); });
    } else {
      std::sort(w.frontier.begin(), w.frontier.end());
    }
    for (size_t k = 0; k < w.frontier.size() && stop == Stop::kNo; ++k) {
      prefetch_ahead(w.frontier, k);
      const mdp::StateIndex s = w.frontier[k];
      // The others' pairs of this round are counted at its end.
      if (pairs_before_round + (w.pairs - mine_before) > options.max_states) {
        stop = Stop::kTooMany;
      }
      // Only worker 0's thread polls (in a serial round it plays every part).
      if ((i == 0 || serial) && stopped(++polled_visits)) stop = Stop::kCancelled;
      queued.Reset(s);
      const uint64_t fresh = pairs.Low(s) & ~expanded[s];
      expanded[s] |= fresh;
      expand_low(i, s, fresh);
    }
  };
  auto take_handed_over = [&](size_t i) {
    auto take = [&](std::vector<uint64_t>& keys) {
      for (const uint64_t key : keys) {
        reach(i, PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key));
      }
      keys.clear();
    };
    for (Worker& other : workers) take(other.outbox[i]);
    take(workers[i].resolved);
  };
  std::barrier expanded_round(sweep_threads, take_misses);
  std::barrier handed_over(sweep_threads, end_round);
  end_round();
  RunTogether(sweep_threads, [&](size_t i) {
    // `finished` changes in the barriers' completions.
    while (!finished) {  // NOLINT(bugprone-infinite-loop)
      if (serial) {      // small rounds: worker 0 plays every part while the others wait
        for (bool more = i == 0; more;) {
          for (size_t j = 0; j < workers.size(); ++j) expand_round(j);
          take_misses();
          for (size_t j = 0; j < workers.size(); ++j) take_handed_over(j);
          const Next next = next_round();
          more = next.serial && !next.finished;
        }
        handed_over.arrive_and_wait();  // ends the last round again: nothing changed
        continue;
      }
      expand_round(i);
      expanded_round.arrive_and_wait();
      take_handed_over(i);
      handed_over.arrive_and_wait();
    }
  });
  if (stop == Stop::kTooMany) return too_many;
  if (stop == Stop::kCancelled) {
    return absl::CancelledError("cancelled while building the product");
  }
  size_t num_pairs = 0;
  for (const Worker& w : workers) num_pairs += w.pairs;
  pairs.Seal();

  // Numbering: by automaton state, then by model state. A preference node's search reads
  // the states of the automaton states that lead to it; numbered by model state, those
  // would be spread thin over the arrays (two to three automaton states per model state
  // here, of which a node reads some), numbered by automaton state they are runs of the
  // model's own order. That halves the node regions' time on the large battery products,
  // and takes a third off a backward pass.
  //
  // First the pairs in model-state order (pair_begin[s] + rank of q), each given its
  // number: per automaton state a counter, from where its block begins. Threads take
  // runs of model states (slices): each counts its own slice's pairs per automaton
  // state, and numbers them from where its part of each block begins.
  const size_t width = global_of_local.size();
  HugeVector<uint32_t> pair_begin(n + 1, 0);
  struct Block {  // per local automaton state: its pairs, choices and transitions
    size_t pairs = 0;
    size_t choices = 0;
    size_t transitions = 0;
  };
  const auto slices = static_cast<size_t>(threads);
  std::vector<mdp::StateIndex> slice_begin;
  for (size_t i = 0; i <= slices; ++i) {
    slice_begin.push_back(static_cast<mdp::StateIndex>(n * i / slices));
  }
  // Per slice and local automaton state: first the sizes, then where the next one goes.
  std::vector<std::vector<Block>> next_in(slices, std::vector<Block>(width));
  std::vector<size_t> slice_pairs(slices + 1, 0);
  ParallelFor(slices, threads, [&](size_t i) {
    std::vector<Block>& count = next_in[i];
    uint32_t before = 0;  // the slice's pairs before s
    for (mdp::StateIndex s = slice_begin[i]; s < slice_begin[i + 1]; ++s) {
      pair_begin[s] = before;
      before += pairs.CountOf(s);
      const size_t choices = model.choice_end(s) - model.choice_begin(s);
      const size_t transitions = model.transition_begin(model.choice_end(s)) -
                                 model.transition_begin(model.choice_begin(s));
      pairs.ForEachOf(s, [&](uint32_t q) {
        ++count[q].pairs;
        count[q].choices += choices;
        count[q].transitions += transitions;
      });
    }
    slice_pairs[i + 1] = before;
  });
  for (size_t i = 0; i < slices; ++i) slice_pairs[i + 1] += slice_pairs[i];
  // Blocks in increasing automaton state, so that Find is two binary searches.
  std::vector<uint32_t> by_automaton_state(width);
  for (uint32_t q = 0; q < width; ++q) by_automaton_state[q] = q;
  std::sort(
      by_automaton_state.begin(), by_automaton_state.end(),
      [&](uint32_t a, uint32_t b) { return global_of_local[a] < global_of_local[b]; });
  Block total;
  std::vector<uint32_t> local_of_block;
  for (const uint32_t q : by_automaton_state) {
    if (std::any_of(next_in.begin(), next_in.end(),
                    [&](const std::vector<Block>& c) { return c[q].pairs > 0; })) {
      p.blocks.push_back({global_of_local[q], static_cast<mdp::StateIndex>(total.pairs)});
      local_of_block.push_back(q);
    }
    for (std::vector<Block>& slice : next_in) {
      const Block size = slice[q];
      slice[q] = total;
      total.pairs += size.pairs;
      total.choices += size.choices;
      total.transitions += size.transitions;
    }
  }
  const size_t num_choices = total.choices;
  const size_t num_transitions = total.transitions;
  if (num_transitions >= std::numeric_limits<uint32_t>::max() ||
      num_choices >= std::numeric_limits<uint32_t>::max()) {
    return absl::ResourceExhaustedError(absl::StrCat("the product has ", num_transitions,
                                                     " transitions and ", num_choices,
                                                     " choices (at most 2^32 - 1 each)"));
  }
  // Each pair's number, and where its choices and transitions begin.
  WriteOnceVector<mdp::StateIndex> number(num_pairs);  // model-state order -> number
  WriteOnceVector<uint32_t> first_transition(num_pairs);
  p.model_state.resize(num_pairs);
  p.automaton_state.resize(num_pairs);
  p.choice_begin.resize(num_pairs + 1);
  ParallelFor(slices, threads, [&](size_t i) {
    std::vector<Block>& next = next_in[i];
    for (mdp::StateIndex s = slice_begin[i]; s < slice_begin[i + 1]; ++s) {
      size_t k = pair_begin[s] + slice_pairs[i];
      pair_begin[s] = static_cast<uint32_t>(k);
      const size_t choices = model.choice_end(s) - model.choice_begin(s);
      const size_t transitions = model.transition_begin(model.choice_end(s)) -
                                 model.transition_begin(model.choice_begin(s));
      pairs.ForEachOf(s, [&](uint32_t q) {
        Block& at = next[q];
        const auto v = static_cast<mdp::StateIndex>(at.pairs++);
        number[k++] = v;
        p.model_state[v] = s;
        p.choice_begin[v] = static_cast<mdp::ChoiceIndex>(at.choices);
        first_transition[v] = static_cast<uint32_t>(at.transitions);
        at.choices += choices;
        at.transitions += transitions;
      });
    }
  });
  pair_begin[n] = static_cast<uint32_t>(num_pairs);
  // The (label, automaton state) pairs that a transition from another automaton state
  // enters: every product transition stepped the automaton through the table.
  std::vector<uint8_t> entered_from_elsewhere(table.size() * width, 0);
  for (size_t l = 0; l < table.size(); ++l) {
    for (uint32_t from = 0; from < table[l].size(); ++from) {
      const uint32_t to = table[l][from];
      if (to != kUnknown && to != from) entered_from_elsewhere[l * width + to] = 1;
    }
  }
  // Per product state, in runs of whole bit words: its automaton state, and whether
  // only its own block enters it.
  p.own_block_predecessors = Bitset(num_pairs);
  const size_t run = (num_pairs / slices + 64) / 64 * 64;
  ParallelFor(slices, threads, [&](size_t i) {
    const size_t end = std::min(num_pairs, (i + 1) * run);
    size_t block = 0;
    for (size_t v = i * run; v < end; ++v) {
      while (block + 1 < p.blocks.size() && v >= p.blocks[block + 1].first) ++block;
      const uint32_t q = local_of_block[block];
      p.automaton_state[v] = p.blocks[block].automaton_state;
      if (entered_from_elsewhere[size_t{label_of_state[p.model_state[v]]} * width + q] ==
          0) {
        p.own_block_predecessors.Set(v);
      }
    }
  });
  auto id = [&](mdp::StateIndex s, uint32_t q) {
    return number[pair_begin[s] + pairs.Rank(s, q)];
  };
  // The table in one array, every entry sweep 2 reads filled by sweep 1.
  std::vector<uint32_t> flat(table.size() * width, kUnknown);
  for (size_t l = 0; l < table.size(); ++l) {
    std::copy(table[l].begin(), table[l].end(), flat.begin() + l * width);
  }

  // Sweep 2: the arrays, sized first (not zeroed: WriteOnceVector) and then written
  // once. It reads the model in order and writes each pair where its number says: a
  // stream of writes per block. A model state's transitions are taken one at a time
  // for all its pairs, so a successor's pair entries are read once, not once per pair
  // (a third off this sweep on the battery gridworlds, two to five pairs per model
  // state). Threads take runs of model states with about equal numbers of pairs.
  p.transition_begin.resize(num_choices + 1);
  p.successor.resize(num_transitions);
  p.state_of_choice.resize(num_choices);
  std::vector<mdp::StateIndex> written_begin;  // per thread: its run of model states
  for (int i = 0; i <= threads; ++i) {
    written_begin.push_back(static_cast<mdp::StateIndex>(
        std::lower_bound(pair_begin.begin(), pair_begin.end() - 1,
                         num_pairs * size_t(i) / size_t(threads)) -
        pair_begin.begin()));
  }
  written_begin.back() = static_cast<mdp::StateIndex>(n);
  std::atomic<bool> cancelled{false};
  ParallelFor(size_t(threads), threads, [&](size_t i) {
    struct Out {            // a pair of the model state at hand
      const uint32_t* row;  // its column of the step table
      uint32_t first_transition;
    };
    std::vector<Out> outs;
    for (mdp::StateIndex s = written_begin[i]; s < written_begin[i + 1]; ++s) {
      if (i == 0 && stopped(size_t{s} + 1)) cancelled = true;  // one thread polls
      if (cancelled) return;
      outs.clear();
      uint32_t k = pair_begin[s];
      const size_t first = model.transition_begin(model.choice_begin(s));
      pairs.ForEachOf(s, [&](uint32_t q) {
        const mdp::StateIndex v = number[k++];
        auto c_out = p.choice_begin[v];
        const uint32_t t_out = first_transition[v];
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
        const size_t label = size_t{successor_label[t]} * width;
        const auto offset = static_cast<uint32_t>(t - first);
        for (const Out& o : outs) {
          p.successor[o.first_transition + offset] = id(to, o.row[label]);
        }
      }
    }
  });
  if (cancelled) return absl::CancelledError("cancelled while building the product");
  p.choice_begin[num_pairs] = static_cast<mdp::ChoiceIndex>(num_choices);
  p.transition_begin[num_choices] = static_cast<uint32_t>(num_transitions);
  for (const uint64_t key : initial_pairs) {
    p.initial_states.push_back(
        id(PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key)));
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
