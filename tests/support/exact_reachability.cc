#include "tests/support/exact_reachability.h"

#include <algorithm>
#include <cassert>
#include <utility>

namespace opportune::testing {
namespace {

// The exact probabilities of every choice's transitions, normalized to sum to 1, in
// one array (chains of 10^5 states: few allocations): At(s, c, j) for transition j
// of choice c of state s.
class Distributions {
 public:
  explicit Distributions(const ExactMdp& m) : first_choice_(m.choices.size() + 1, 0) {
    for (size_t s = 0; s < m.choices.size(); ++s) {
      first_choice_[s + 1] = first_choice_[s] + m.choices[s].size();
      for (const ExactChoice& c : m.choices[s]) {
        offset_.push_back(p_.size());
        mpq_class sum = 0;
        for (const ExactTransition& t : c.transitions) {
          p_.emplace_back(t.probability);  // exact: a double is a dyadic rational
          sum += p_.back();
        }
        if (sum == 1) continue;
        for (size_t j = offset_.back(); j < p_.size(); ++j) p_[j] /= sum;
      }
    }
  }
  const mpq_class& At(int s, int c, size_t j) const {
    return p_[offset_[first_choice_[size_t(s)] + size_t(c)] + j];
  }

 private:
  std::vector<size_t> first_choice_;  // per state, and one past the last
  std::vector<size_t> offset_;        // per choice: its first transition in p_
  std::vector<mpq_class> p_;
};

// Whether choice c of state s may be played: every choice, or only the strategy's.
bool Allowed(const std::vector<int>* strategy, int s, int c) {
  return strategy == nullptr || (*strategy)[s] == c;
}

// The states from which some strategy (or, with `strategy`, that strategy) reaches the
// target with positive probability: the least fixed point of "target, or a choice
// with a transition that exits or enters the set", found backwards breadth first from
// the target (a worklist, so that chains of 10^5 states cost their length). `joined_by`
// receives, per state of the set but the target, the choice that added it: it enters
// a state added before (or exits), so under these choices every state of the set
// reaches the target with positive probability.
std::vector<bool> Positive(const ExactMdp& m, const std::vector<int>* strategy,
                           std::vector<int>& joined_by) {
  const int n = m.num_states();
  std::vector<bool> in(m.target);
  joined_by.assign(n, -1);
  // Predecessors: (state, choice) per successor, over allowed choices.
  std::vector<std::vector<std::pair<int, int>>> pred(n);
  std::vector<int> queue;
  for (int s = 0; s < n; ++s) {
    if (in[s]) queue.push_back(s);
  }
  for (int s = 0; s < n; ++s) {
    for (int c = 0; c < static_cast<int>(m.choices[s].size()); ++c) {
      if (!Allowed(strategy, s, c)) continue;
      for (const ExactTransition& t : m.choices[s][c].transitions) {
        if (!(t.probability > 0)) continue;
        if (t.exits && !in[s]) {
          in[s] = true;
          joined_by[s] = c;
          queue.push_back(s);
        }
        pred[t.successor].emplace_back(s, c);
      }
    }
  }
  for (size_t head = 0; head < queue.size(); ++head) {
    for (const auto& [s, c] : pred[queue[head]]) {
      if (in[s]) continue;
      in[s] = true;
      joined_by[s] = c;
      queue.push_back(s);
    }
  }
  return in;
}

// Strongly connected components (Tarjan, iterative: chains of 10^5 states), in the
// order they complete, which puts every component after the ones it can reach.
// Edges: allowed choices' transitions that neither exit nor enter the target.
std::vector<std::vector<int>> Components(const ExactMdp& m,
                                         const std::vector<int>* strategy) {
  const int n = m.num_states();
  std::vector<std::vector<int>> succ(n);
  for (int s = 0; s < n; ++s) {
    if (m.target[s]) continue;
    for (int c = 0; c < static_cast<int>(m.choices[s].size()); ++c) {
      if (!Allowed(strategy, s, c)) continue;
      for (const ExactTransition& t : m.choices[s][c].transitions) {
        if (t.probability > 0 && !t.exits && !m.target[t.successor]) {
          succ[s].push_back(t.successor);
        }
      }
    }
  }
  std::vector<int> index(n, -1), low(n, 0), stack;
  std::vector<bool> on_stack(n, false);
  std::vector<std::vector<int>> out;
  int counter = 0;
  std::vector<std::pair<int, size_t>> frames;  // (state, next successor position)
  for (int root = 0; root < n; ++root) {
    if (index[root] >= 0) continue;
    frames.emplace_back(root, 0);
    index[root] = low[root] = counter++;
    stack.push_back(root);
    on_stack[root] = true;
    while (!frames.empty()) {
      auto& [v, next] = frames.back();
      if (next < succ[v].size()) {
        const int w = succ[v][next++];
        if (index[w] < 0) {
          index[w] = low[w] = counter++;
          stack.push_back(w);
          on_stack[w] = true;
          frames.emplace_back(w, 0);
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], index[w]);
        }
        continue;
      }
      const int done = v;
      frames.pop_back();
      if (!frames.empty()) {
        low[frames.back().first] = std::min(low[frames.back().first], low[done]);
      }
      if (low[done] == index[done]) {
        std::vector<int> component;
        int w;
        do {
          w = stack.back();
          stack.pop_back();
          on_stack[w] = false;
          component.push_back(w);
        } while (w != done);
        out.push_back(std::move(component));
      }
    }
  }
  return out;
}

// Solves x = A x + b exactly (Gauss-Jordan) for the states `unknown` of one component,
// every other state's x known: row s is choice[s]'s, successors among `unknown` go to
// A, exits, the target and known states to b. The caller guarantees the system is
// nonsingular (every unknown state reaches the target or leaves the component with
// positive probability under the choices).
void SolveComponent(const ExactMdp& m, const Distributions& dist,
                    const std::vector<int>& choice, const std::vector<int>& unknown,
                    std::vector<int>& local, std::vector<mpq_class>& x) {
  const int k = static_cast<int>(unknown.size());
  if (k == 1) {  // most components of a chain: x = b / (1 - stay)
    const int s = unknown[0];
    const ExactChoice& c = m.choices[s][choice[s]];
    mpq_class b = 0, stay = 0;
    for (size_t j = 0; j < c.transitions.size(); ++j) {
      const ExactTransition& t = c.transitions[j];
      const mpq_class& p = dist.At(s, choice[s], j);
      if (t.exits) {
        b += p;
      } else if (t.successor == s) {
        stay += p;
      } else if (x[t.successor] != 0) {
        b += p * x[t.successor];
      }
    }
    x[s] = b / (1 - stay);
    return;
  }
  for (int i = 0; i < k; ++i) local[unknown[i]] = i;
  // Rows of (I - A | b).
  std::vector<std::vector<mpq_class>> a(k, std::vector<mpq_class>(k + 1, 0));
  for (int i = 0; i < k; ++i) {
    const int s = unknown[i];
    a[i][i] += 1;
    const ExactChoice& c = m.choices[s][choice[s]];
    for (size_t j = 0; j < c.transitions.size(); ++j) {
      const ExactTransition& t = c.transitions[j];
      const mpq_class& p = dist.At(s, choice[s], j);
      if (t.exits) {
        a[i][k] += p;
      } else if (local[t.successor] >= 0) {
        a[i][local[t.successor]] -= p;
      } else if (x[t.successor] != 0) {
        a[i][k] += p * x[t.successor];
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
  for (int i = 0; i < k; ++i) {
    x[unknown[i]] = a[i][k];
    local[unknown[i]] = -1;
  }
}

mpq_class ChoiceValue(const ExactMdp& m, const Distributions& dist, int s, int c,
                      const std::vector<mpq_class>& x) {
  const ExactChoice& choice = m.choices[s][c];
  mpq_class v = 0;
  for (size_t j = 0; j < choice.transitions.size(); ++j) {
    const ExactTransition& t = choice.transitions[j];
    v += dist.At(s, c, j) * (t.exits ? mpq_class(1) : x[t.successor]);
  }
  return v;
}

// Component by component, successors first: the values of the states a component
// reaches outside itself are final when it is solved, so each is a small exact
// problem (long chains of components stay linear in their length).
std::vector<mpq_class> SolveByComponents(const ExactMdp& m,
                                         const std::vector<int>* strategy) {
  const int n = m.num_states();
  const Distributions dist(m);
  std::vector<int> joined_by;
  const std::vector<bool> positive = Positive(m, strategy, joined_by);
  std::vector<mpq_class> x(n, 0);
  for (int s = 0; s < n; ++s) {
    if (m.target[s]) x[s] = 1;
  }
  std::vector<int> choice = strategy != nullptr ? *strategy : joined_by;
  std::vector<int> local(n, -1);
  for (const std::vector<int>& component : Components(m, strategy)) {
    std::vector<int> unknown;
    for (const int s : component) {
      if (positive[s] && !m.target[s]) unknown.push_back(s);
    }
    if (unknown.empty()) continue;
    if (strategy != nullptr) {
      SolveComponent(m, dist, choice, unknown, local, x);
      continue;
    }
    // Policy iteration from the choices that added each state to the positive set:
    // switch only to strictly better choices. Values never decrease, so no switch
    // closes a set that avoids the target, every system stays nonsingular, and it
    // ends at the optimum (finitely many strategies).
    SolveComponent(m, dist, choice, unknown, local, x);
    for (bool improved = true; improved;) {
      improved = false;
      for (const int s : unknown) {
        mpq_class best = ChoiceValue(m, dist, s, choice[s], x);
        for (int c = 0; c < static_cast<int>(m.choices[s].size()); ++c) {
          const mpq_class v = ChoiceValue(m, dist, s, c, x);
          if (v > best) {
            best = v;
            choice[s] = c;
            improved = true;
          }
        }
      }
      if (improved) SolveComponent(m, dist, choice, unknown, local, x);
    }
  }
  return x;
}

}  // namespace

std::vector<mpq_class> ExactMaxReachability(const ExactMdp& m) {
  return SolveByComponents(m, nullptr);
}

std::vector<mpq_class> ExactStrategyValue(const ExactMdp& m,
                                          const std::vector<int>& strategy) {
  return SolveByComponents(m, &strategy);
}

}  // namespace opportune::testing
