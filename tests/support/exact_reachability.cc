#include "tests/support/exact_reachability.h"

#include <cassert>
#include <utility>

namespace opportune::testing {
namespace {

// The exact probabilities of a choice's transitions, normalized to sum to 1.
std::vector<mpq_class> Distribution(const ExactChoice& c) {
  std::vector<mpq_class> p;
  mpq_class sum = 0;
  for (const ExactTransition& t : c.transitions) {
    p.emplace_back(t.probability);
    sum += p.back();
  }
  for (mpq_class& x : p) x /= sum;
  return p;
}

// The states from which some strategy (or, with `strategy`, that strategy) reaches the
// target with positive probability: the least fixed point of "target, or a choice
// with a transition that exits or enters the set".
std::vector<bool> Positive(const ExactMdp& m, const std::vector<int>* strategy) {
  const int n = m.num_states();
  std::vector<bool> in(m.target);
  for (bool changed = true; changed;) {
    changed = false;
    for (int s = 0; s < n; ++s) {
      if (in[s]) continue;
      for (int c = 0; c < static_cast<int>(m.choices[s].size()); ++c) {
        if (strategy != nullptr && (*strategy)[s] != c) continue;
        for (const ExactTransition& t : m.choices[s][c].transitions) {
          if (t.probability > 0 && (t.exits || in[t.successor])) {
            in[s] = true;
            changed = true;
          }
        }
      }
    }
  }
  return in;
}

// Solves x = A x + b for the states in `unknown` (exactly, Gauss-Jordan), where
// row s of (A, b) is the chosen choice's: successors in `unknown` go to A, exits and
// target successors to b. The caller guarantees the system is nonsingular (every
// unknown state reaches the target with positive probability under the choices).
std::vector<mpq_class> Solve(const ExactMdp& m, const std::vector<int>& choice,
                             const std::vector<bool>& unknown) {
  const int n = m.num_states();
  std::vector<int> index(n, -1);
  std::vector<int> states;
  for (int s = 0; s < n; ++s) {
    if (unknown[s]) {
      index[s] = static_cast<int>(states.size());
      states.push_back(s);
    }
  }
  const int k = static_cast<int>(states.size());
  // Rows of (I - A | b).
  std::vector<std::vector<mpq_class>> a(k, std::vector<mpq_class>(k + 1, 0));
  for (int i = 0; i < k; ++i) {
    const int s = states[i];
    a[i][i] += 1;
    const ExactChoice& c = m.choices[s][choice[s]];
    const std::vector<mpq_class> distribution = Distribution(c);
    for (size_t j = 0; j < c.transitions.size(); ++j) {
      const ExactTransition& t = c.transitions[j];
      const mpq_class& p = distribution[j];
      if (t.exits || m.target[t.successor]) {
        a[i][k] += p;
      } else if (unknown[t.successor]) {
        a[i][index[t.successor]] -= p;
      }
    }
  }
  for (int col = 0; col < k; ++col) {
    int pivot = col;
    while (pivot < k && a[pivot][col] == 0) ++pivot;
    assert(pivot < k && "singular system: a state cannot reach the target");
    std::swap(a[pivot], a[col]);
    const mpq_class inv = 1 / a[col][col];
    for (int j = col; j <= k; ++j) a[col][j] *= inv;
    for (int i = 0; i < k; ++i) {
      if (i == col || a[i][col] == 0) continue;
      const mpq_class f = a[i][col];
      for (int j = col; j <= k; ++j) a[i][j] -= f * a[col][j];
    }
  }
  std::vector<mpq_class> x(n, 0);
  for (int s = 0; s < n; ++s) {
    if (m.target[s]) x[s] = 1;
  }
  for (int i = 0; i < k; ++i) x[states[i]] = a[i][k];
  return x;
}

mpq_class ChoiceValue(const ExactChoice& c, const std::vector<mpq_class>& x) {
  const std::vector<mpq_class> distribution = Distribution(c);
  mpq_class v = 0;
  for (size_t j = 0; j < c.transitions.size(); ++j) {
    const ExactTransition& t = c.transitions[j];
    v += distribution[j] * (t.exits ? mpq_class(1) : x[t.successor]);
  }
  return v;
}

}  // namespace

std::vector<mpq_class> ExactMaxReachability(const ExactMdp& m) {
  const int n = m.num_states();
  const std::vector<bool> positive = Positive(m, nullptr);
  // A first strategy under which every positive state reaches the target with
  // positive probability: a choice that enters the set in the order states joined it.
  std::vector<int> choice(n, -1);
  std::vector<bool> reached(m.target);
  for (bool changed = true; changed;) {
    changed = false;
    for (int s = 0; s < n; ++s) {
      if (reached[s] || !positive[s]) continue;
      for (int c = 0; c < static_cast<int>(m.choices[s].size()) && !reached[s]; ++c) {
        for (const ExactTransition& t : m.choices[s][c].transitions) {
          if (t.probability > 0 && (t.exits || reached[t.successor])) {
            choice[s] = c;
            reached[s] = true;
            changed = true;
            break;
          }
        }
      }
    }
  }
  std::vector<bool> unknown(n, false);
  for (int s = 0; s < n; ++s) unknown[s] = positive[s] && !m.target[s];
  // Policy iteration: switch only to strictly better choices. Values never decrease,
  // so no switch closes a set that avoids the target, and every system stays
  // nonsingular; it ends at the optimum (finitely many strategies).
  std::vector<mpq_class> x = Solve(m, choice, unknown);
  for (bool improved = true; improved;) {
    improved = false;
    for (int s = 0; s < n; ++s) {
      if (!unknown[s]) continue;
      mpq_class best = ChoiceValue(m.choices[s][choice[s]], x);
      for (int c = 0; c < static_cast<int>(m.choices[s].size()); ++c) {
        const mpq_class v = ChoiceValue(m.choices[s][c], x);
        if (v > best) {
          best = v;
          choice[s] = c;
          improved = true;
        }
      }
    }
    if (improved) x = Solve(m, choice, unknown);
  }
  return x;
}

std::vector<mpq_class> ExactStrategyValue(const ExactMdp& m,
                                          const std::vector<int>& strategy) {
  const int n = m.num_states();
  const std::vector<bool> positive = Positive(m, &strategy);
  std::vector<bool> unknown(n, false);
  for (int s = 0; s < n; ++s) unknown[s] = positive[s] && !m.target[s];
  return Solve(m, strategy, unknown);
}

}  // namespace opportune::testing
