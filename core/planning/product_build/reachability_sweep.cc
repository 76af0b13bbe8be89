#include "core/planning/product_build/reachability_sweep.h"

#include <algorithm>
#include <atomic>
#include <barrier>
#include <bit>
#include <utility>

#include "absl/base/attributes.h"
#include "absl/strings/str_cat.h"
#include "core/mdp/graph_view.h"
#include "core/planning/product_build/state_owners.h"
#include "core/planning/product_build/stop_poll.h"
#include "core/util/bitset.h"
#include "core/util/parallel_for.h"
#include "core/util/prefetch.h"

namespace opportune::planning::product_build {
namespace {

enum class SweepStop { kNo, kTooMany, kCancelled };

// What the threads share during a round. Each thread writes only the pairs, the
// `expanded` words and the `queued` bits of the model states it owns (whole words, see
// StateOwners), and `stop`; the step table is read-only here.
struct SweepShared {
  const mdp::Mdp& model;
  const LabelTable& labels;
  const StepTable& table;
  const StateOwners& owners;
  size_t max_pairs;
  PairSet pairs;
  HugeVector<uint64_t> expanded;  // per model state: its pairs expanded so far
  Bitset queued;                  // model states with pairs to expand
  std::atomic<SweepStop> stop{SweepStop::kNo};
};

// One owner's part of the sweep. Its thread calls ExpandRound and then, after every
// owner has expanded, TakeHandedOver; between rounds, one thread calls ResolveMisses.
class SweepWorker {
 public:
  SweepWorker(size_t index, SweepShared& shared)
      : index_(index),
        lo_(shared.owners.begin(index)),
        hi_(shared.owners.end(index)),
        shared_(shared),
        outbox_(shared.owners.count()) {}

  size_t pairs() const { return pairs_; }
  // Model states and hashed pairs to expand in the next round.
  size_t pending() const { return next_frontier_.size() + high_work_.size(); }

  // Adds (s, q); s must be this worker's.
  ABSL_ATTRIBUTE_ALWAYS_INLINE void Reach(mdp::StateIndex s, uint32_t q) {
    if (!shared_.pairs.Insert(s, q, index_)) return;
    ++pairs_;
    if (q >= 64) {
      high_work_.push_back(PairSet::Key(s, q));
    } else {
      Enqueue(s);
    }
  }

  // Expands this worker's new pairs: hashed pairs first, then its frontier in
  // model-state order. `pairs_before_round` counts every owner's pairs at the round's
  // start (the others' pairs of this round are counted at its end). `poll` is given
  // to the one thread that polls the caller.
  void ExpandRound(size_t pairs_before_round, StopPoll* poll) {
    const size_t mine_before = pairs_;
    while (!high_work_.empty() && shared_.stop == SweepStop::kNo) {
      const uint64_t key = high_work_.back();
      high_work_.pop_back();
      ExpandOne(PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key));
    }
    frontier_.swap(next_frontier_);
    next_frontier_.clear();
    // Scanning the bits costs a word per 64 states, sorting a few comparisons per
    // entry.
    if (frontier_.size() * 1024 > size_t{hi_ - lo_}) {
      frontier_.clear();
      shared_.queued.ForEachInRange(
          lo_, hi_, [&](size_t s) { frontier_.push_back(mdp::StateIndex(s)); });
    } else {
      std::sort(frontier_.begin(), frontier_.end());
    }
    for (size_t k = 0; k < frontier_.size() && shared_.stop == SweepStop::kNo; ++k) {
      PrefetchAhead(k);
      const mdp::StateIndex s = frontier_[k];
      if (pairs_before_round + (pairs_ - mine_before) > shared_.max_pairs) {
        shared_.stop = SweepStop::kTooMany;
      }
      if (poll != nullptr && poll->StopRequested()) shared_.stop = SweepStop::kCancelled;
      shared_.queued.Reset(s);
      const uint64_t fresh = shared_.pairs.Low(s) & ~shared_.expanded[s];
      shared_.expanded[s] |= fresh;
      ExpandLow(s, fresh);
    }
  }

  // Adds the pairs that every worker found for this one, and those its misses led to.
  void TakeHandedOver(std::vector<SweepWorker>& all) {
    for (SweepWorker& other : all) Take(other.outbox_[index_]);
    Take(resolved_);
  }

  // Between rounds, on one thread: takes this worker's missing steps in the table and
  // hands the pairs they lead to to their owners.
  void ResolveMisses(StepTable& table, std::vector<SweepWorker>& all) {
    for (const Miss& m : misses_) {
      all[shared_.owners.Of(m.to)].resolved_.push_back(
          PairSet::Key(m.to, table.Take(m.q, m.label)));
    }
    misses_.clear();
  }

 private:
  struct Miss {  // a transition whose automaton step is not in the table yet
    mdp::StateIndex to;
    uint32_t q;
    uint32_t label;
  };

  // The hot paths, per product transition, are forced inline: GCC does not inline them
  // into a round that is called from two places.

  // Queues model state s, which has new pairs, for the next round.
  ABSL_ATTRIBUTE_ALWAYS_INLINE void Enqueue(mdp::StateIndex s) {
    if (!shared_.queued.Test(s)) {
      shared_.queued.Set(s);
      next_frontier_.push_back(s);
    }
  }

  bool Owns(mdp::StateIndex s) const { return s >= lo_ && s < hi_; }

  // The successor's pair through transition t from (its state, q), as the step table
  // says, or a miss to take at the round's end.
  ABSL_ATTRIBUTE_ALWAYS_INLINE void StepOne(size_t t, uint32_t q) {
    const mdp::StateIndex to = shared_.model.successor(t);
    const uint32_t label = shared_.labels.OfSuccessor(t);
    const uint32_t next = shared_.table.Known(q, label);
    if (next == StepTable::kUnknown) {
      misses_.push_back(Miss{to, q, label});
    } else if (Owns(to)) {
      Reach(to, next);
    } else {
      outbox_[shared_.owners.Of(to)].push_back(PairSet::Key(to, next));
    }
  }

  // A pair beyond the first 64 automaton states of s.
  ABSL_ATTRIBUTE_ALWAYS_INLINE void ExpandOne(mdp::StateIndex s, uint32_t q) {
    const mdp::Mdp& model = shared_.model;
    const size_t end = model.transition_begin(model.choice_end(s));
    for (size_t t = model.transition_begin(model.choice_begin(s)); t < end; ++t) {
      StepOne(t, q);
    }
  }

  // The new pairs (s, q) for the q < 64 in `fresh`, all at once: per transition, the
  // automaton states that stay put on its successor's label go over as one word, the
  // others one by one.
  ABSL_ATTRIBUTE_ALWAYS_INLINE void ExpandLow(mdp::StateIndex s, uint64_t fresh) {
    const mdp::Mdp& model = shared_.model;
    const size_t end = model.transition_begin(model.choice_end(s));
    for (size_t t = model.transition_begin(model.choice_begin(s)); t < end; ++t) {
      const uint64_t stay = fresh & shared_.table.Stays(shared_.labels.OfSuccessor(t));
      if (stay != 0) {
        const mdp::StateIndex to = model.successor(t);
        if (Owns(to)) {
          const uint64_t added = shared_.pairs.InsertLow(to, stay);
          if (added != 0) {
            pairs_ += static_cast<size_t>(std::popcount(added));
            Enqueue(to);
          }
        } else {
          std::vector<uint64_t>& out = outbox_[shared_.owners.Of(to)];
          for (uint64_t bits = stay; bits != 0; bits &= bits - 1) {
            out.push_back(
                PairSet::Key(to, static_cast<uint32_t>(std::countr_zero(bits))));
          }
        }
      }
      for (uint64_t bits = fresh & ~stay; bits != 0; bits &= bits - 1) {
        StepOne(t, static_cast<uint32_t>(std::countr_zero(bits)));
      }
    }
  }

  // The frontier says which model states come next: their rows are fetched ahead
  // (choices 12 states ahead, transitions 8, successors 4, the successors' pair bits
  // 2), so that the cache misses of a round overlap (the battery gridworlds' rounds
  // are a battery level each: states far apart).
  void PrefetchAhead(size_t k) const {
    const mdp::GraphView g = shared_.model;
    const size_t size = frontier_.size();
    if (k + 12 < size) {
      g.PrefetchChoiceBegin(frontier_[k + 12]);
      PrefetchForRead(&shared_.expanded[frontier_[k + 12]]);
      shared_.pairs.Prefetch(frontier_[k + 12]);
    }
    if (k + 8 < size) g.PrefetchTransitionBegin(g.choice_begin(frontier_[k + 8]));
    if (k + 4 < size) {
      const size_t t = g.transition_begin(g.choice_begin(frontier_[k + 4]));
      g.PrefetchSuccessor(t);
      shared_.labels.PrefetchSuccessor(t);
    }
    if (k + 2 < size) {
      const mdp::StateIndex s = frontier_[k + 2];
      const size_t end = g.transition_begin(g.choice_end(s));
      for (size_t t = g.transition_begin(g.choice_begin(s)); t < end; ++t) {
        shared_.pairs.Prefetch(g.successor(t));
      }
    }
  }

  void Take(std::vector<uint64_t>& keys) {
    for (const uint64_t key : keys) {
      Reach(PairSet::ModelStateOf(key), PairSet::AutomatonStateOf(key));
    }
    keys.clear();
  }

  size_t index_;
  mdp::StateIndex lo_;  // the model states owned: lo_ .. hi_ - 1
  mdp::StateIndex hi_;
  SweepShared& shared_;
  HugeVector<mdp::StateIndex> frontier_;
  HugeVector<mdp::StateIndex> next_frontier_;
  std::vector<uint64_t> high_work_;
  std::vector<std::vector<uint64_t>> outbox_;  // per owner: pairs found for it
  std::vector<Miss> misses_;
  std::vector<uint64_t> resolved_;  // own pairs found through misses
  size_t pairs_ = 0;                // pairs added
};

// The rounds: every owner expands, then (one thread) the misses are resolved, then
// every owner takes what was handed over, then (one thread) the next round is
// decided. Rounds with few model states run on one thread while the others wait:
// meeting at a barrier costs more than expanding a few thousand states.
class Sweep {
 public:
  Sweep(const mdp::Mdp& model, const LabelTable& labels, StepTable& table,
        const ProductOptions& options, int threads)
      : options_(options),
        owners_(model, threads),
        table_(table),
        shared_{model,
                labels,
                table,
                owners_,
                options.max_states,
                PairSet(model.num_states(), owners_.count()),
                HugeVector<uint64_t>(model.num_states(), 0),
                Bitset(model.num_states())},
        poll_(options.should_stop) {
    workers_.reserve(owners_.count());
    for (size_t i = 0; i < owners_.count(); ++i) workers_.emplace_back(i, shared_);
  }

  // Adds a start pair; whether it was new.
  bool AddStart(mdp::StateIndex s0, uint32_t q0) {
    SweepWorker& owner = workers_[owners_.Of(s0)];
    const size_t before = owner.pairs();
    owner.Reach(s0, q0);
    return owner.pairs() != before;
  }

  absl::Status Run() {
    round_ = Decide();
    std::barrier expanded(static_cast<ptrdiff_t>(workers_.size()),
                          [this]() noexcept { ResolveMisses(); });
    std::barrier handed_over(static_cast<ptrdiff_t>(workers_.size()),
                             [this]() noexcept { round_ = Decide(); });
    const bool together = RunTogether(static_cast<int>(workers_.size()), [&](size_t i) {
      // round_ changes only in the barriers' completions.
      while (!round_.finished) {  // NOLINT(bugprone-infinite-loop)
        if (round_.serial) {
          // Worker 0's thread plays every part while the others wait. It decides
          // locally (the others may still be reading round_) until a round is large.
          for (bool more = i == 0; more;) {
            for (SweepWorker& w : workers_) w.ExpandRound(pairs_before_round_, &poll_);
            ResolveMisses();
            for (SweepWorker& w : workers_) w.TakeHandedOver(workers_);
            const RoundDecision next = Decide();
            more = next.serial && !next.finished;
          }
          handed_over.arrive_and_wait();  // decides again: nothing changed
          continue;
        }
        workers_[i].ExpandRound(pairs_before_round_, i == 0 ? &poll_ : nullptr);
        expanded.arrive_and_wait();
        workers_[i].TakeHandedOver(workers_);
        handed_over.arrive_and_wait();
      }
    });
    if (!together) {
      // The system gave no threads: the caller's plays every part of every round, in
      // the order the barriers impose, to the same product.
      while (!round_.finished) {
        for (SweepWorker& w : workers_) w.ExpandRound(pairs_before_round_, &poll_);
        ResolveMisses();
        for (SweepWorker& w : workers_) w.TakeHandedOver(workers_);
        round_ = Decide();
      }
    }
    switch (shared_.stop.load()) {
      case SweepStop::kTooMany:
        return absl::ResourceExhaustedError(
            absl::StrCat("the product has more than ", options_.max_states, " states"));
      case SweepStop::kCancelled:
        return absl::CancelledError("cancelled while building the product");
      case SweepStop::kNo:
        break;
    }
    return absl::OkStatus();
  }

  size_t count() const {
    size_t total = 0;
    for (const SweepWorker& w : workers_) total += w.pairs();
    return total;
  }
  PairSet TakePairs() {
    shared_.pairs.Seal();
    return std::move(shared_.pairs);
  }

 private:
  struct RoundDecision {
    bool finished = false;
    bool serial = false;  // the round is small: one thread does it all
  };

  // Between rounds, on one thread.
  void ResolveMisses() {
    for (SweepWorker& w : workers_) w.ResolveMisses(table_, workers_);
  }
  // Between rounds, on one thread: the pairs so far, and whether the next round is
  // small or none.
  RoundDecision Decide() {
    size_t pending = 0;
    for (const SweepWorker& w : workers_) pending += w.pending();
    pairs_before_round_ = count();
    if (pairs_before_round_ > options_.max_states) shared_.stop = SweepStop::kTooMany;
    return {pending == 0 || shared_.stop != SweepStop::kNo,
            pending < options_.min_parallel_round};
  }

  const ProductOptions& options_;
  StateOwners owners_;
  StepTable& table_;  // written only between rounds
  SweepShared shared_;
  std::vector<SweepWorker> workers_;
  StopPoll poll_;  // used by one thread: worker 0's
  // Written between rounds only (a barrier's completion, or worker 0's thread in a
  // serial stretch while the others wait); read by the threads during rounds.
  size_t pairs_before_round_ = 0;
  // Written only in a barrier's completion; the threads read it between barriers.
  RoundDecision round_;
};

}  // namespace

absl::StatusOr<ReachablePairs> FindReachablePairs(const mdp::Mdp& model,
                                                  const LabelTable& labels,
                                                  uint32_t initial, StepTable& table,
                                                  const ProductOptions& options,
                                                  int threads) {
  Sweep sweep(model, labels, table, options, threads);
  std::vector<uint64_t> starts;
  for (const mdp::StateIndex s0 :
       options.starts.empty() ? model.initial_states() : options.starts) {
    if (s0 >= model.num_states()) {
      return absl::InvalidArgumentError(absl::StrCat("start state ", s0,
                                                     " is out of range (the model has ",
                                                     model.num_states(), " states)"));
    }
    const uint32_t q0 = table.Start(initial, s0);
    if (sweep.AddStart(s0, q0)) starts.push_back(PairSet::Key(s0, q0));
  }
  if (absl::Status status = sweep.Run(); !status.ok()) return status;
  return ReachablePairs{sweep.TakePairs(), sweep.count(), std::move(starts)};
}

}  // namespace opportune::planning::product_build
