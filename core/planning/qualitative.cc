#include "core/planning/qualitative.h"

namespace opportune::planning {

Predecessors::Predecessors(const mdp::Mdp& m) : begin_(m.num_states() + 1, 0) {
  for (size_t t = 0; t < m.num_transitions(); ++t) ++begin_[m.successor(t) + 1];
  for (size_t s = 0; s < m.num_states(); ++s) begin_[s + 1] += begin_[s];
  choices_.resize(m.num_transitions());
  std::vector<uint32_t> fill(begin_.begin(), begin_.end() - 1);
  for (ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      choices_[fill[m.successor(t)]++] = c;
    }
  }
}

namespace {

bool Enabled(const ReachabilityQuery& q, ChoiceIndex c) {
  return q.enabled == nullptr || q.enabled->Test(c);
}
bool Avoided(const ReachabilityQuery& q, StateIndex s) {
  return q.avoid != nullptr && q.avoid->Test(s) && !q.target->Test(s);
}

// Backward breadth-first search from the target over choices allowed by `usable`,
// restricted to states allowed by `allowed`. Marks `reached` and records for each
// reached non-target state the choice that reached it (a successor one step closer).
template <typename Usable, typename Allowed>
void BackwardSearch(const mdp::Mdp& m, const Predecessors& pred, const Bitset& target,
                    Usable usable, Allowed allowed, Bitset& reached,
                    std::vector<ChoiceIndex>& strategy, std::vector<StateIndex>& queue) {
  queue.clear();
  for (StateIndex s = 0; s < m.num_states(); ++s) {
    if (target.Test(s) && allowed(s)) {
      reached.Set(s);
      queue.push_back(s);
    }
  }
  for (size_t head = 0; head < queue.size(); ++head) {
    const StateIndex t = queue[head];
    for (const ChoiceIndex* c = pred.begin(t); c != pred.end(t); ++c) {
      const StateIndex s = m.state_of_choice(*c);
      if (reached.Test(s) || !allowed(s) || !usable(*c)) continue;
      reached.Set(s);
      strategy[s] = *c;
      queue.push_back(s);
    }
  }
}

}  // namespace

ReachabilityResult PositiveRegion(const mdp::Mdp& m, const Predecessors& pred,
                                  const ReachabilityQuery& q) {
  const size_t n = m.num_states();
  ReachabilityResult r{Bitset(n), std::vector<ChoiceIndex>(n, kNoChoice),
                       Bitset(m.num_choices()), 1};
  std::vector<StateIndex> queue;
  BackwardSearch(
      m, pred, *q.target, [&](ChoiceIndex c) { return Enabled(q, c); },
      [&](StateIndex s) { return !Avoided(q, s); }, r.region, r.strategy, queue);
  for (ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    const StateIndex s = m.state_of_choice(c);
    if (!r.region.Test(s) || q.target->Test(s) || !Enabled(q, c)) continue;
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      if (r.region.Test(m.successor(t))) {
        r.permissive.Set(c);
        break;
      }
    }
  }
  return r;
}

ReachabilityResult AlmostSureRegion(const mdp::Mdp& m, const Predecessors& pred,
                                    const ReachabilityQuery& q) {
  const size_t n = m.num_states();
  const Bitset& target = *q.target;
  Bitset alive_state(n, true);
  Bitset alive_choice(m.num_choices());
  std::vector<uint32_t> live_choices(n, 0);
  for (ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    if (Enabled(q, c)) {
      alive_choice.Set(c);
      ++live_choices[m.state_of_choice(c)];
    }
  }
  std::vector<StateIndex> dying;  // dead states whose entering choices are not yet killed
  auto kill_state = [&](StateIndex s) {
    alive_state.Reset(s);
    dying.push_back(s);
  };
  for (StateIndex s = 0; s < n; ++s) {
    if (Avoided(q, s) || (!target.Test(s) && live_choices[s] == 0)) kill_state(s);
  }
  ReachabilityResult r{Bitset(n), std::vector<ChoiceIndex>(n, kNoChoice),
                       Bitset(m.num_choices()), 0};
  std::vector<StateIndex> queue;
  while (true) {
    ++r.rounds;
    // (a) A choice that can enter a dead state is lost; a non-target state that loses
    // all its choices dies too.
    while (!dying.empty()) {
      const StateIndex d = dying.back();
      dying.pop_back();
      for (const ChoiceIndex* c = pred.begin(d); c != pred.end(d); ++c) {
        if (!alive_choice.Test(*c)) continue;
        alive_choice.Reset(*c);
        const StateIndex s = m.state_of_choice(*c);
        if (--live_choices[s] == 0 && alive_state.Test(s) && !target.Test(s))
          kill_state(s);
      }
    }
    // (b) Keep the states that can still reach the target with the remaining choices.
    Bitset reached(n);
    std::fill(r.strategy.begin(), r.strategy.end(), kNoChoice);
    BackwardSearch(
        m, pred, target, [&](ChoiceIndex c) { return alive_choice.Test(c); },
        [&](StateIndex s) { return alive_state.Test(s); }, reached, r.strategy, queue);
    bool removed = false;
    for (StateIndex s = 0; s < n; ++s) {
      if (alive_state.Test(s) && !reached.Test(s)) {
        kill_state(s);
        removed = true;
      }
    }
    if (!removed) {
      r.region = std::move(reached);
      break;
    }
  }
  for (ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    const StateIndex s = m.state_of_choice(c);
    if (r.region.Test(s) && !target.Test(s) && alive_choice.Test(c)) r.permissive.Set(c);
  }
  return r;
}

}  // namespace opportune::planning
