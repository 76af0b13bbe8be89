#include "core/planning/qualitative.h"

#include <algorithm>

#include "core/util/parallel_for.h"

namespace opportune::planning {

Predecessors::Predecessors(mdp::GraphView m, int threads)
    : begin_(m.num_states() + 1, 0) {
  const size_t n = m.num_states();
  choices_.resize(m.num_transitions());
  // Threads take runs of choices with about equal numbers of transitions (one run on
  // small graphs, where starting a thread costs more). Each counts its run's entries
  // per state, then writes them from where its part of the state's list begins, so the
  // lists come out as on one thread, in increasing choice order.
  const size_t parts = m.num_transitions() < (size_t{1} << 16)
                           ? 1
                           : static_cast<size_t>(std::max(1, threads));
  std::vector<ChoiceIndex> part_begin(parts + 1, ChoiceIndex(m.num_choices()));
  for (size_t i = 0; i < parts; ++i) {
    // The first choice whose transitions begin at or past i / parts of them.
    const size_t goal = m.num_transitions() * i / parts;
    size_t lo = 0;
    size_t hi = m.num_choices();
    while (lo < hi) {
      const size_t mid = (lo + hi) / 2;
      if (m.transition_begin(ChoiceIndex(mid)) < goal) {
        lo = mid + 1;
      } else {
        hi = mid;
      }
    }
    part_begin[i] = ChoiceIndex(lo);
  }
  // Per part: its entries per state, then where its next entry for the state goes.
  std::vector<HugeVector<uint32_t>> fill(parts);
  ParallelFor(parts, threads, [&](size_t i) {
    fill[i].assign(n, 0);
    const size_t end = m.transition_begin(part_begin[i + 1]);
    for (size_t t = m.transition_begin(part_begin[i]); t < end; ++t) {
      ++fill[i][m.successor(t)];
    }
  });
  for (size_t s = 0; s < n; ++s) {
    uint32_t at = begin_[s];
    for (HugeVector<uint32_t>& f : fill) {
      const uint32_t count = f[s];
      f[s] = at;
      at += count;
    }
    begin_[s + 1] = at;
  }
  ParallelFor(parts, threads, [&](size_t i) {
    HugeVector<uint32_t>& next = fill[i];
    for (ChoiceIndex c = part_begin[i]; c < part_begin[i + 1]; ++c) {
      for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
        choices_[next[m.successor(t)]++] = c;
      }
    }
  });
}

namespace {

bool Enabled(const ReachabilityQuery& q, ChoiceIndex c) {
  return q.enabled == nullptr || q.enabled->Test(c);
}
bool Avoided(const ReachabilityQuery& q, StateIndex s) {
  return q.avoid != nullptr && q.avoid->Test(s) && !q.target->Test(s);
}

// A search's queue says which predecessor lists come next: their offsets are fetched
// 16 states ahead, the lists 8 ahead and the lists' choices' states 4 ahead, so that
// the cache misses of a search overlap instead of coming one after another: on one
// thread, 4% off the node regions and 10% off the improvement MDP of the 16.7 M-
// transition battery-100 product, 10% off the battery-100 model's region. Smaller
// graphs stay mostly in the caches, and there the prefetches only cost (10-20% on the
// battery products of 0.3-1.8 M transitions), so they are made from 2^22 transitions.
constexpr size_t kPrefetchFromTransitions = size_t{1} << 22;
void PrefetchAhead(mdp::GraphView m, const Predecessors& pred,
                   const HugeVector<StateIndex>& work, size_t head) {
  if (head + 16 < work.size()) pred.PrefetchOffset(work[head + 16]);
  if (head + 8 < work.size()) pred.PrefetchList(work[head + 8]);
  if (head + 4 < work.size()) {
    const StateIndex u = work[head + 4];
    for (const ChoiceIndex* c = pred.begin(u); c != pred.end(u); ++c) {
      m.PrefetchStateOfChoice(*c);
    }
  }
}

// Backward breadth-first search from the target over choices allowed by `usable`.
// `visited` comes in with the states the search must not enter (dead or avoided) and
// leaves with the reached states added: one bit test per predecessor entry. The
// predecessors of `closed` targets are targets, so their lists are not read. Records
// for each reached non-target state the choice that reached it (a successor one step
// closer to the target) in `strategy`, which is scratch space: only the entries of
// reached non-target states are meaningful.
template <typename Usable>
void BackwardSearch(mdp::GraphView m, const Predecessors& pred, const Bitset& target,
                    const Bitset* closed, const std::vector<ChoiceIndex>& exit_choices,
                    Usable usable, Bitset& visited, ChoiceIndex* strategy,
                    HugeVector<StateIndex>& queue) {
  queue.clear();
  target.ForEach([&](size_t s) {
    if (visited.Test(s)) return;
    visited.Set(s);
    if (closed == nullptr || !closed->Test(s)) queue.push_back(StateIndex(s));
  });
  // Choices that can jump to the target by an exit transition win at once.
  for (ChoiceIndex c : exit_choices) {
    const StateIndex s = m.state_of_choice(c);
    if (visited.Test(s) || !usable(c)) continue;
    visited.Set(s);
    strategy[s] = c;
    queue.push_back(s);
  }
  const bool prefetch = m.num_transitions() >= kPrefetchFromTransitions;
  for (size_t head = 0; head < queue.size(); ++head) {
    if (prefetch) PrefetchAhead(m, pred, queue, head);
    const StateIndex t = queue[head];
    for (const ChoiceIndex* c = pred.begin(t); c != pred.end(t); ++c) {
      const StateIndex s = m.state_of_choice(*c);
      if (visited.Test(s) || !usable(*c)) continue;
      visited.Set(s);
      strategy[s] = *c;
      queue.push_back(s);
    }
  }
}

bool Exits(const ReachabilityQuery& q, StateIndex from, StateIndex to) {
  return q.exits != nullptr && q.exits->Exits(from, to);
}

// The enabled choices with an exit transition, in order.
std::vector<ChoiceIndex> ExitChoices(mdp::GraphView m, const ReachabilityQuery& q) {
  std::vector<ChoiceIndex> out;
  if (q.exits == nullptr) return out;
  if (q.exits->transitions != nullptr) {
    for (const auto& [c, v] : *q.exits->transitions) {
      if ((out.empty() || out.back() != c) && Enabled(q, c) &&
          (q.exits->into == nullptr || q.exits->into->Test(v))) {
        out.push_back(c);
      }
    }
    return out;
  }
  for (StateIndex s = 0; s < m.num_states(); ++s) {
    for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
      if (!Enabled(q, c)) continue;
      for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
        if (q.exits->Exits(s, m.successor(t))) {
          out.push_back(c);
          break;
        }
      }
    }
  }
  return out;
}

// The states the search may enter: all but the avoided ones.
Bitset Blocked(const ReachabilityQuery& q, size_t n) {
  Bitset blocked(n);
  if (q.avoid != nullptr) {
    q.avoid->ForEach([&](size_t s) {
      if (!q.target->Test(s)) blocked.Set(s);
    });
  }
  return blocked;
}

}  // namespace

ReachabilityResult PositiveRegion(mdp::GraphView m, const Predecessors& pred,
                                  const ReachabilityQuery& q) {
  const size_t n = m.num_states();
  ReachabilityResult r{Bitset(n), RegionStrategy(), Bitset(m.num_choices()), 1, Bitset()};
  HugeVector<StateIndex> queue;
  ScratchArray<ChoiceIndex> strategy(n);
  const Bitset blocked = Blocked(q, n);
  r.region = blocked;
  BackwardSearch(
      m, pred, *q.target, q.closed_targets, ExitChoices(m, q),
      [&](ChoiceIndex c) { return Enabled(q, c); }, r.region, strategy.data(), queue);
  r.region &= blocked.Complement();
  r.strategy = RegionStrategy(r.region, [&](StateIndex s) {
    return q.target->Test(s) ? kNoChoice : strategy[s];
  });
  r.region.ForEach([&](size_t i) {
    const auto s = StateIndex(i);
    if (q.target->Test(s)) return;
    for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
      if (!Enabled(q, c)) continue;
      for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
        if (r.region.Test(m.successor(t)) || Exits(q, s, m.successor(t))) {
          r.permissive.Set(c);
          break;
        }
      }
    }
  });
  return r;
}

ReachabilityResult AlmostSureRegion(mdp::GraphView m, const Predecessors& pred,
                                    const ReachabilityQuery& q) {
  const size_t n = m.num_states();
  const Bitset& target = *q.target;
  Bitset alive_state(n, true);
  Bitset alive_choice =
      q.enabled != nullptr ? *q.enabled : Bitset(m.num_choices(), /*value=*/true);
  std::vector<StateIndex> dying;  // dead states whose entering choices are not yet killed
  auto kill_state = [&](StateIndex s) {
    alive_state.Reset(s);
    dying.push_back(s);
  };
  // A state's choices are consecutive, so "has it a choice left?" is a word-wise test
  // on the bits next to the one just cleared: no per-state counters to keep.
  auto has_live_choice = [&](StateIndex s) {
    return alive_choice.AnyInRange(m.choice_begin(s), m.choice_end(s));
  };
  bool all_choices_alive = q.enabled == nullptr;
  bool killed_since_search = false;
  // Choices of dead states are never looked at again, so only live states' choices
  // are cleared.
  auto kill_choice = [&](ChoiceIndex c, StateIndex s) {
    all_choices_alive = false;
    killed_since_search = true;
    alive_choice.Reset(c);
    if (!target.Test(s) && !has_live_choice(s)) kill_state(s);
  };
  // Without avoid set or enabled mask no state is dead from the start (every state
  // of a valid model has a choice).
  if (q.avoid != nullptr || q.enabled != nullptr) {
    for (StateIndex s = 0; s < n; ++s) {
      if (Avoided(q, s) || (!target.Test(s) && !has_live_choice(s))) kill_state(s);
    }
  }
  ReachabilityResult r{Bitset(n), RegionStrategy(), Bitset(m.num_choices()), 0, Bitset()};
  ScratchArray<ChoiceIndex> strategy(n);
  // With no state dead before the first search, that search is the positive region.
  const bool nothing_dead_at_start = dying.empty();
  HugeVector<StateIndex> queue;
  const std::vector<ChoiceIndex> exit_choices = ExitChoices(m, q);
  while (true) {
    ++r.rounds;
    // (a) A choice that can enter a dead state is lost; a non-target state that loses
    // all its choices dies too.
    // Last in, first out: a state killed just now has its list and its
    // predecessors' bits in cache (first in, first out was half again slower).
    while (!dying.empty()) {
      const StateIndex d = dying.back();
      dying.pop_back();
      for (const ChoiceIndex* c = pred.begin(d); c != pred.end(d); ++c) {
        const StateIndex s = m.state_of_choice(*c);
        if (alive_state.Test(s) && alive_choice.Test(*c) && !Exits(q, s, d)) {
          kill_choice(*c, s);
        }
      }
    }
    // (b) Keep the states that can still reach the target with the remaining choices.
    // When cutting the unreached states off took no choice from the reached ones, the
    // search would find them all again: they are the region.
    if (r.rounds > 1 && !killed_since_search) {
      r.region = alive_state;
      break;
    }
    killed_since_search = false;
    Bitset reached = alive_state.Complement();
    if (all_choices_alive) {  // the first round of an unrestricted query
      BackwardSearch(
          m, pred, target, q.closed_targets, exit_choices,
          [](ChoiceIndex) { return true; }, reached, strategy.data(), queue);
    } else {
      BackwardSearch(
          m, pred, target, q.closed_targets, exit_choices,
          [&](ChoiceIndex c) { return alive_choice.Test(c); }, reached, strategy.data(),
          queue);
    }
    reached &= alive_state;
    if (r.rounds == 1 && nothing_dead_at_start) r.positive = reached;
    // The unreached states die. Their entering choices are found from whichever side
    // is cheaper: backward over the dead states' predecessor lists, or forward over
    // the choices of the surviving states. Only the smaller of the two sets is looked
    // at state by state, so a round costs time in proportion to the states that can
    // still reach the target, not to the whole product: after the first round, most
    // states of a product are usually dead (they cannot reach this node at all).
    const size_t dead = alive_state.CountNotIn(reached);
    if (dead == 0) {
      r.region = std::move(reached);
      break;
    }
    bool backward = false;
    if (dead <= reached.Count()) {
      size_t backward_cost = 0;
      alive_state.ForEachNotIn(reached, [&](size_t d) {
        backward_cost +=
            static_cast<size_t>(pred.end(StateIndex(d)) - pred.begin(StateIndex(d)));
      });
      size_t forward_cost = 0;
      reached.ForEach([&](size_t s) {
        forward_cost += m.transition_begin(m.choice_end(StateIndex(s))) -
                        m.transition_begin(m.choice_begin(StateIndex(s)));
      });
      backward = backward_cost <= forward_cost;
    }
    if (backward) {
      alive_state.ForEachNotIn(reached, [&](size_t d) { kill_state(StateIndex(d)); });
    } else {
      alive_state &= reached;
      reached.ForEach([&](size_t i) {
        const auto s = StateIndex(i);
        if (target.Test(s) || !alive_state.Test(s)) return;
        for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
          if (!alive_choice.Test(c)) continue;
          for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
            if (!alive_state.Test(m.successor(t)) && !Exits(q, s, m.successor(t))) {
              kill_choice(c, s);
              break;
            }
          }
        }
      });
    }
  }
  // Region states keep the last round's progressing choice (the last search reached
  // them all); all others have none.
  r.strategy = RegionStrategy(
      r.region, [&](StateIndex s) { return target.Test(s) ? kNoChoice : strategy[s]; });
  r.region.ForEach([&](size_t i) {
    const auto s = StateIndex(i);
    if (target.Test(s)) return;
    for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
      if (alive_choice.Test(c)) r.permissive.Set(c);
    }
  });
  return r;
}

}  // namespace opportune::planning
