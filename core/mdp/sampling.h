// What randomness does in a model, drawn: the one sampler of the simulations, the
// CLI's simulated fleet and the service benchmarks.
#ifndef OPPORTUNE_CORE_MDP_SAMPLING_H_
#define OPPORTUNE_CORE_MDP_SAMPLING_H_

#include <cstddef>
#include <random>

#include "absl/strings/string_view.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

// A transition of choice c drawn by the probabilities (the last takes what rounding
// leaves of 1).
template <typename Rng>
size_t SampleTransition(const Mdp& m, ChoiceIndex c, Rng& rng) {
  double u = std::uniform_real_distribution<double>(0, 1)(rng);
  for (size_t t = m.transition_begin(c); t + 1 < m.transition_end(c); ++t) {
    u -= m.probability(t);
    if (u < 0) return t;
  }
  return m.transition_end(c) - 1;
}

// The choice named `action` at s; the state's first choice when none is.
inline ChoiceIndex ChoiceNamed(const Mdp& m, StateIndex s, absl::string_view action) {
  for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
    if (m.action(c) == action) return c;
  }
  return m.choice_begin(s);
}

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_SAMPLING_H_
