// The product against its definition: random small MDPs and random formulas; every
// product state, choice and transition is checked against the model and the DFA's own
// transition function, and the product holds exactly the reachable pairs.
#include "core/planning/product.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <deque>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/automata/translate.h"
#include "core/planning/build_product.h"
#include "core/planning/qualitative.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::planning {
namespace {

mdp::Mdp RandomLabeledMdp(std::mt19937_64& rng) {
  auto pick = [&](int lo, int hi) {
    return std::uniform_int_distribution<int>(lo, hi)(rng);
  };
  const int n = pick(1, 25);
  mdp::MdpBuilder b({"a", "b", "c", "unused"});
  for (int s = 0; s < n; ++s) {
    b.AddState(static_cast<mdp::Label>(pick(0, 15)));
    const int choices = pick(1, 3);
    for (int c = 0; c < choices; ++c) {
      b.AddChoice(absl::StrCat("act", c));
      const int k = std::min(pick(1, 3), n);  // distinct successors: at most n
      std::set<int> targets;
      while (static_cast<int>(targets.size()) < k) targets.insert(pick(0, n - 1));
      for (int t : targets) b.AddTransition(t, 1.0 / k);
    }
  }
  b.AddInitialState(0);
  if (n > 1 && pick(0, 1) == 0) b.AddInitialState(n - 1);
  return *std::move(b).Build();
}

automata::Label DfaLabel(const automata::Dfa& dfa, const mdp::Mdp& m, mdp::StateIndex s) {
  std::vector<std::string> props;
  for (size_t i = 0; i < m.propositions().size(); ++i) {
    if (((m.label(s) >> i) & 1) != 0) props.push_back(m.propositions()[i]);
  }
  return dfa.LabelOf(props);
}

// Checks a product against the definition, independently of how it was built.
void ExpectMatchesTheDefinition(const mdp::Mdp& m, const automata::Dfa& dfa,
                                const Product& p) {
  // Pairs are distinct and grouped by automaton state, in blocks that cover the
  // product in increasing automaton state, each in increasing model state; Find finds
  // each pair, and no pair that is not there.
  std::set<std::pair<mdp::StateIndex, uint32_t>> pairs;
  for (mdp::StateIndex x = 0; x < p.num_states(); ++x) {
    ASSERT_TRUE(pairs.emplace(p.model_state[x], p.automaton_state[x]).second);
  }
  ASSERT_EQ(p.blocks.empty(), p.num_states() == 0);
  std::set<uint32_t> block_states;
  for (size_t b = 0; b < p.blocks.size(); ++b) {
    const mdp::StateIndex first = p.blocks[b].first;
    const mdp::StateIndex last =
        b + 1 < p.blocks.size() ? p.blocks[b + 1].first : mdp::StateIndex(p.num_states());
    ASSERT_LT(first, last) << "empty block " << b;
    ASSERT_TRUE(block_states.insert(p.blocks[b].automaton_state).second);
    if (b > 0) {
      ASSERT_LT(p.blocks[b - 1].automaton_state, p.blocks[b].automaton_state);
    }
    for (mdp::StateIndex x = first; x < last; ++x) {
      ASSERT_EQ(p.automaton_state[x], p.blocks[b].automaton_state);
      if (x > first) {
        ASSERT_LT(p.model_state[x - 1], p.model_state[x]);
      }
    }
  }
  if (!p.blocks.empty()) {
    ASSERT_EQ(p.blocks[0].first, 0u);
  }
  for (mdp::StateIndex x = 0; x < p.num_states(); ++x) {
    ASSERT_EQ(p.Find(p.model_state[x], p.automaton_state[x]), x);
  }
  for (mdp::StateIndex s = 0; s < m.num_states(); ++s) {
    for (uint32_t q = 0; q < static_cast<uint32_t>(dfa.num_states()) + 2; ++q) {
      if (pairs.count({s, q}) == 0) {
        ASSERT_EQ(p.Find(s, q), Product::kNoProductState) << s << " " << q;
      }
    }
  }
  // Initial states: (s0, delta(q0, L(s0))).
  ASSERT_EQ(p.initial_states.size(), m.initial_states().size());
  for (size_t k = 0; k < m.initial_states().size(); ++k) {
    const mdp::StateIndex s0 = m.initial_states()[k];
    const mdp::StateIndex x0 = p.initial_states[k];
    EXPECT_EQ(p.model_state[x0], s0);
    EXPECT_EQ(p.automaton_state[x0], dfa.Successor(dfa.initial(), DfaLabel(dfa, m, s0)));
  }
  // Every product choice mirrors the model's, each transition moves the DFA on the
  // successor's label.
  const mdp::GraphView pm = p.graph();
  EXPECT_EQ(pm.num_transitions(), p.num_transitions());
  for (mdp::StateIndex x = 0; x < pm.num_states(); ++x) {
    const mdp::StateIndex s = p.model_state[x];
    ASSERT_EQ(pm.choice_end(x) - pm.choice_begin(x), m.choice_end(s) - m.choice_begin(s));
    EXPECT_EQ(p.automaton_label[s], DfaLabel(dfa, m, s));
    for (uint32_t k = 0; k < m.choice_end(s) - m.choice_begin(s); ++k) {
      const mdp::ChoiceIndex pc = pm.choice_begin(x) + k;
      const mdp::ChoiceIndex mc = m.choice_begin(s) + k;
      EXPECT_EQ(pm.state_of_choice(pc), x);
      EXPECT_EQ(p.ModelChoice(m, pc), mc);
      ASSERT_EQ(pm.transition_end(pc) - pm.transition_begin(pc),
                m.transition_end(mc) - m.transition_begin(mc));
      for (size_t j = 0; j < m.transition_end(mc) - m.transition_begin(mc); ++j) {
        const size_t pt = pm.transition_begin(pc) + j;
        const size_t mt = m.transition_begin(mc) + j;
        const mdp::StateIndex y = pm.successor(pt);
        EXPECT_EQ(p.ModelTransition(m, pc, pt), mt);
        EXPECT_EQ(p.model_state[y], m.successor(mt));
        EXPECT_EQ(p.automaton_state[y],
                  dfa.Successor(p.automaton_state[x], DfaLabel(dfa, m, m.successor(mt))));
      }
    }
  }
  // A state is marked as entered from its own block only exactly when no transition
  // from another automaton state enters a state with its model label and automaton
  // state.
  std::set<std::pair<mdp::Label, uint32_t>> entered_from_elsewhere;
  for (mdp::ChoiceIndex c = 0; c < pm.num_choices(); ++c) {
    for (size_t t = pm.transition_begin(c); t < pm.transition_end(c); ++t) {
      const mdp::StateIndex y = pm.successor(t);
      if (p.automaton_state[pm.state_of_choice(c)] != p.automaton_state[y]) {
        entered_from_elsewhere.emplace(m.label(p.model_state[y]), p.automaton_state[y]);
      }
    }
  }
  ASSERT_EQ(p.own_block_predecessors.size(), p.num_states());
  for (mdp::StateIndex y = 0; y < p.num_states(); ++y) {
    EXPECT_EQ(p.own_block_predecessors.Test(y),
              entered_from_elsewhere.count(
                  {m.label(p.model_state[y]), p.automaton_state[y]}) == 0)
        << "state " << y;
  }
  // Exactly the reachable pairs: an independent search over (s, q) finds as many.
  std::set<std::pair<mdp::StateIndex, uint32_t>> seen;
  std::deque<std::pair<mdp::StateIndex, uint32_t>> queue;
  for (mdp::StateIndex s0 : m.initial_states()) {
    auto start = std::make_pair(s0, dfa.Successor(dfa.initial(), DfaLabel(dfa, m, s0)));
    if (seen.insert(start).second) queue.push_back(start);
  }
  while (!queue.empty()) {
    const auto [s, q] = queue.front();
    queue.pop_front();
    for (size_t t = m.transition_begin(m.choice_begin(s));
         t < m.transition_end(m.choice_end(s) - 1); ++t) {
      const auto next = std::make_pair(
          m.successor(t), dfa.Successor(q, DfaLabel(dfa, m, m.successor(t))));
      if (seen.insert(next).second) queue.push_back(next);
    }
  }
  EXPECT_EQ(seen, pairs);
}

TEST(Product, MatchesTheDefinitionOnRandomModelsAndFormulas) {
  std::mt19937_64 rng(77);
  size_t total_states = 0;
  for (int i = 0; i < 1500; ++i) {
    const mdp::Mdp m = RandomLabeledMdp(rng);
    const std::string formula =
        testing::Print(testing::RandomScLtl(rng, 3, 8), {"a", "b", "c"}, 1);
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(formula);
    ASSERT_TRUE(dfa.ok());
    ProductOptions options;
    options.threads = 1 + i % 4;  // the arrays are written in slices, one per thread
    absl::StatusOr<Product> p = BuildProduct(m, *dfa, options);
    ASSERT_TRUE(p.ok()) << p.status();
    ASSERT_NO_FATAL_FAILURE(ExpectMatchesTheDefinition(m, *dfa, *p))
        << formula << ", " << options.threads << " threads";
    total_states += p->num_states();
  }
  EXPECT_GT(total_states, 15000u);
}

// More than 64 automaton states meet one model state: the pairs beyond the 64 kept
// as bits per model state are hashed, and must be numbered and found all the same.
TEST(Product, ManyAutomatonStatesPerModelStateMatchTheDefinition) {
  // a, b, a, b, ... 45 times each, in order: a chain of about 90 DFA states.
  std::string formula = "true";
  for (int i = 0; i < 90; ++i) {
    formula = absl::StrCat("F (", i % 2 == 0 ? "a" : "b", " & X (", formula, "))");
  }
  absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(formula);
  ASSERT_TRUE(dfa.ok()) << dfa.status();
  ASSERT_GT(dfa->num_states(), 80u);
  std::mt19937_64 rng(5);
  size_t most = 0;
  for (int i = 0; i < 40; ++i) {
    const mdp::Mdp m = RandomLabeledMdp(rng);
    ProductOptions options;
    options.threads = 1 + i % 3;
    absl::StatusOr<Product> p = BuildProduct(m, *dfa, options);
    ASSERT_TRUE(p.ok()) << p.status();
    ASSERT_NO_FATAL_FAILURE(ExpectMatchesTheDefinition(m, *dfa, *p));
    std::vector<size_t> pairs_of(m.num_states(), 0);
    for (mdp::StateIndex x = 0; x < p->num_states(); ++x) {
      most = std::max(most, ++pairs_of[p->model_state[x]]);
    }
  }
  EXPECT_GT(most, 64u);  // the hashed pairs were exercised
}

// Long thin models: a few chains through thousands of states in random order, with
// rare branches. A round of the reachability sweep then has only a handful of model
// states, which it sorts instead of scanning the bits of all of them.
TEST(Product, ThinFrontiersOnLongChainsMatchTheDefinition) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 12; ++i) {
    const int n = 3000 + static_cast<int>(rng() % 3000);
    std::vector<int> order(static_cast<size_t>(n));
    for (int s = 0; s < n; ++s) order[static_cast<size_t>(s)] = s;
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<int> next(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) {  // three chains, each a cycle through a third
      const int chain = k % 3;
      const int step = k + 3 < n ? k + 3 : chain;
      next[static_cast<size_t>(order[static_cast<size_t>(k)])] =
          order[static_cast<size_t>(step)];
    }
    mdp::MdpBuilder b({"a", "b", "c"});
    for (int s = 0; s < n; ++s) {
      b.AddState(static_cast<mdp::Label>(rng() % 8));
      b.AddChoice("go");
      if (rng() % 100 == 0) {
        b.AddTransition(next[static_cast<size_t>(s)], 0.5);
        b.AddTransition(static_cast<int>(rng() % static_cast<uint64_t>(n)), 0.5);
      } else {
        b.AddTransition(next[static_cast<size_t>(s)], 1.0);
      }
    }
    for (int k = 0; k < 3; ++k) b.AddInitialState(order[static_cast<size_t>(k)]);
    absl::StatusOr<mdp::Mdp> m = std::move(b).Build();
    ASSERT_TRUE(m.ok()) << m.status();
    const std::string formula =
        testing::Print(testing::RandomScLtl(rng, 3, 8), {"a", "b", "c"}, 1);
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(formula);
    ASSERT_TRUE(dfa.ok());
    ProductOptions options;
    options.threads = 1 + i % 2;
    absl::StatusOr<Product> p = BuildProduct(*m, *dfa, options);
    ASSERT_TRUE(p.ok()) << p.status();
    ASSERT_NO_FATAL_FAILURE(ExpectMatchesTheDefinition(*m, *dfa, *p)) << formula;
    EXPECT_GE(p->num_states(), size_t(n) / 2);
  }
}

// Larger random models, whose states split into several owners' ranges: successors
// near the state (within 40) or anywhere, so that rounds hand pairs over between
// threads.
mdp::Mdp RandomWideMdp(std::mt19937_64& rng, int n) {
  auto pick = [&](int lo, int hi) {
    return std::uniform_int_distribution<int>(lo, hi)(rng);
  };
  mdp::MdpBuilder b({"a", "b", "c"});
  for (int s = 0; s < n; ++s) {
    b.AddState(static_cast<mdp::Label>(pick(0, 3) == 0 ? pick(0, 7) : 0));
    const int choices = pick(1, 2);
    for (int c = 0; c < choices; ++c) {
      b.AddChoice(absl::StrCat("act", c));
      const int k = pick(1, 3);
      std::set<int> targets;
      while (static_cast<int>(targets.size()) < k) {
        targets.insert(pick(0, 9) == 0 ? pick(0, n - 1)
                                       : std::clamp(s + pick(-40, 40), 0, n - 1));
      }
      for (int t : targets) b.AddTransition(t, 1.0 / k);
    }
  }
  b.AddInitialState(pick(0, n - 1));
  return *std::move(b).Build();
}

void ExpectSameProduct(const Product& a, const Product& b) {
  ASSERT_EQ(a.num_states(), b.num_states());
  ASSERT_EQ(a.num_choices(), b.num_choices());
  ASSERT_EQ(a.num_transitions(), b.num_transitions());
  for (size_t x = 0; x < a.num_states(); ++x) {
    ASSERT_EQ(a.model_state[x], b.model_state[x]) << x;
    ASSERT_EQ(a.automaton_state[x], b.automaton_state[x]) << x;
    ASSERT_EQ(a.choice_begin[x], b.choice_begin[x]) << x;
  }
  for (size_t t = 0; t < a.num_transitions(); ++t) {
    ASSERT_EQ(a.successor[t], b.successor[t]) << t;
  }
  EXPECT_EQ(a.initial_states, b.initial_states);
  EXPECT_EQ(a.own_block_predecessors, b.own_block_predecessors);
}

// The reachability sweep on 2-4 threads, each owning a range of model states: every
// round parallel (min_parallel_round 0), or only the large ones (the default). The
// product is the definition's and the same as one thread's, also when more than 64
// automaton states meet one model state (hashed pairs, owned per thread).
TEST(Product, ParallelSweepFindsTheSameProductWithAnyThreadCount) {
  std::string chain = "true";  // a, b, a, b, ...: about 80 DFA states
  for (int i = 0; i < 80; ++i) {
    chain = absl::StrCat("F (", i % 2 == 0 ? "a" : "b", " & X (", chain, "))");
  }
  std::mt19937_64 rng(2026);
  size_t hashed = 0;
  for (int i = 0; i < 40; ++i) {
    const mdp::Mdp m = RandomWideMdp(rng, 200 + static_cast<int>(rng() % 2000));
    const std::string formula =
        i % 6 == 0 ? chain
                   : testing::Print(testing::RandomScLtl(rng, 3, 8), {"a", "b", "c"}, 1);
    absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl(formula);
    ASSERT_TRUE(dfa.ok()) << dfa.status();
    absl::StatusOr<Product> one = BuildProduct(m, *dfa);
    ASSERT_TRUE(one.ok()) << one.status();
    ASSERT_NO_FATAL_FAILURE(ExpectMatchesTheDefinition(m, *dfa, *one)) << formula;
    for (const auto& [threads, min_round] :
         {std::pair{2, 0}, std::pair{3, 0}, std::pair{4, 0}, std::pair{2, 2048}}) {
      SCOPED_TRACE(absl::StrCat(formula, ", ", threads, " threads, rounds from ",
                                min_round, " states parallel"));
      ProductOptions options;
      options.threads = threads;
      options.min_parallel_round = size_t(min_round);
      absl::StatusOr<Product> p = BuildProduct(m, *dfa, options);
      ASSERT_TRUE(p.ok()) << p.status();
      ASSERT_NO_FATAL_FAILURE(ExpectSameProduct(*one, *p));
    }
    std::vector<size_t> pairs_of(m.num_states(), 0);
    for (mdp::StateIndex x = 0; x < one->num_states(); ++x) {
      if (++pairs_of[one->model_state[x]] > 64) ++hashed;
    }
  }
  EXPECT_GT(hashed, 0u);  // the hashed pairs were exercised
}

// The parallel sweep keeps the limits: too many pairs is RESOURCE_EXHAUSTED, and
// should_stop (polled by one thread only) cancels it.
TEST(Product, ParallelSweepStopsAtTheLimitAndWhenAsked) {
  std::mt19937_64 rng(3);
  const mdp::Mdp m = RandomWideMdp(rng, 300000);
  absl::StatusOr<automata::Dfa> dfa = automata::TranslateScLtl("F (a & X b)");
  ASSERT_TRUE(dfa.ok()) << dfa.status();
  ProductOptions options;
  options.threads = 2;
  options.min_parallel_round = 0;
  absl::StatusOr<Product> full = BuildProduct(m, *dfa, options);
  ASSERT_TRUE(full.ok()) << full.status();
  ASSERT_GT(full->num_states(), 200000u);
  options.max_states = full->num_states() - 1;
  absl::StatusOr<Product> capped = BuildProduct(m, *dfa, options);
  EXPECT_EQ(capped.status().code(), absl::StatusCode::kResourceExhausted)
      << capped.status();
  options.max_states = full->num_states();
  EXPECT_TRUE(BuildProduct(m, *dfa, options).ok());
  // Only the first call says stop: the sweep's own poll must act on it (the array
  // writing that follows polls too, but would be told to go on).
  std::atomic<int> inside{0};
  bool overlapped = false;
  int calls = 0;
  options.should_stop = [&] {
    if (inside.fetch_add(1) != 0) overlapped = true;
    const bool answer = ++calls == 1;
    inside.fetch_sub(1);
    return answer;
  };
  absl::StatusOr<Product> stopped = BuildProduct(m, *dfa, options);
  EXPECT_EQ(stopped.status().code(), absl::StatusCode::kCancelled) << stopped.status();
  EXPECT_FALSE(overlapped);
}

// Predecessor lists are the definition's: for each state, the choices with a
// transition into it, in increasing order, once per such transition; on any number of
// threads.
TEST(Predecessors, AreTheDefinitions) {
  std::mt19937_64 rng(8);
  const mdp::Mdp m = RandomWideMdp(rng, 30000);
  ASSERT_GE(m.num_transitions(), size_t{1} << 16);  // large enough for threads
  std::vector<std::vector<mdp::ChoiceIndex>> expected(m.num_states());
  for (mdp::ChoiceIndex c = 0; c < m.num_choices(); ++c) {
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      expected[m.successor(t)].push_back(c);
    }
  }
  for (int threads : {1, 2, 3, 7}) {
    const Predecessors pred(m, threads);
    for (mdp::StateIndex v = 0; v < m.num_states(); ++v) {
      ASSERT_EQ(std::vector<mdp::ChoiceIndex>(pred.begin(v), pred.end(v)), expected[v])
          << "state " << v << ", " << threads << " threads";
    }
  }
}

TEST(Product, UndeclaredPropositionsAreAnError) {
  mdp::MdpBuilder b({"a"});
  b.AddState(1);
  b.AddChoice("stay");
  b.AddTransition(0, 1);
  b.AddInitialState(0);
  const mdp::Mdp m = *std::move(b).Build();
  absl::StatusOr<Product> p = BuildProduct(m, *automata::TranslateScLtl("F a & F typo"));
  ASSERT_FALSE(p.ok());
  EXPECT_THAT(std::string(p.status().message()), ::testing::HasSubstr("`typo`"));
}

TEST(Product, WithAPreferenceAutomatonTracksNodes) {
  // A line a <- 0 -> b where the robot picks a side; PO1-like preferences.
  mdp::MdpBuilder b({"a", "b", "e"});
  b.AddState(0);
  b.AddChoice("left");
  b.AddTransition(1, 1);
  b.AddChoice("right");
  b.AddTransition(2, 1);
  b.AddState(1);  // a
  b.AddChoice("stay");
  b.AddTransition(1, 1);
  b.AddState(2);  // b
  b.AddChoice("stay");
  b.AddTransition(2, 1);
  b.SetLabel(1, 1);
  b.SetLabel(2, 2);
  b.AddInitialState(0);
  const mdp::Mdp m = *std::move(b).Build();
  auto spec = preferences::ParseSpecification(
      "outcome A = F a\noutcome B = F b\noutcome E = F e\nB > A\nE > A\n");
  auto order = preferences::BuildPreferenceOrder(*spec);
  auto automaton = preferences::PreferenceAutomaton::Build(
      std::make_shared<const preferences::PreferenceOrder>(*order));
  absl::StatusOr<Product> p = BuildProduct(m, **automaton);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->num_states(), 3u);
  std::set<std::string> nodes;
  for (mdp::StateIndex x = 0; x < p->num_states(); ++x) {
    const auto node = (*automaton)->node((*automaton)->NodeOf(p->automaton_state[x]));
    nodes.insert(node.IsBottom()
                     ? "bottom"
                     : (*automaton)->order().outcome(std::countr_zero(node.mp)).Label());
  }
  EXPECT_EQ(nodes, (std::set<std::string>{"bottom", "A", "B"}));
}

}  // namespace
}  // namespace opportune::planning
