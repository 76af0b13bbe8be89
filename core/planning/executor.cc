#include "core/planning/executor.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/bounded_text.h"
#include "core/util/outward_decimal.h"

namespace opportune::planning {

const char* RuleName(Rule rule) {
  switch (rule) {
    case Rule::kSasi:
      return "SASI";
    case Rule::kSpi:
      return "SPI";
    case Rule::kAlmostSure:
      return "almost-sure";
    case Rule::kNoWinningAction:
      return "no winning action";
  }
  return "?";
}

Executor::Executor(std::shared_ptr<const Plan> plan, Mode mode)
    : plan_(std::move(plan)), mode_(mode) {}

absl::Status Executor::CheckMode() const {
  if (mode_ == Mode::kMaxProbability && plan_->improvement_probability() == nullptr) {
    return absl::FailedPreconditionError(
        "the max-probability mode needs a plan solved with improvement probabilities "
        "(SolveOptions::improvement_probabilities)");
  }
  return absl::OkStatus();
}

absl::StatusOr<Decision> Executor::Start(mdp::StateIndex model_state) {
  if (absl::Status mode = CheckMode(); !mode.ok()) return mode;
  absl::StatusOr<StateIndex> v = plan_->StartState(model_state);
  if (!v.ok()) return v.status();
  last_ = Decide(*v, /*improved=*/false, /*force_replan=*/true);
  return *last_;
}

absl::StatusOr<Decision> Executor::Resync(mdp::StateIndex model_state,
                                          uint32_t automaton_state) {
  if (absl::Status mode = CheckMode(); !mode.ok()) return mode;
  if (model_state >= plan_->model().num_states()) {
    return absl::InvalidArgumentError(
        absl::StrCat("state ", model_state, " is out of range (the model has ",
                     plan_->model().num_states(), " states)"));
  }
  absl::StatusOr<StateIndex> v = plan_->ProductState(model_state, automaton_state);
  if (!v.ok()) return v.status();
  last_ = Decide(*v, /*improved=*/false, /*force_replan=*/true);
  return *last_;
}

absl::StatusOr<Decision> Executor::Restore(mdp::StateIndex model_state,
                                           uint32_t automaton_state, Rule rule, int aim,
                                           bool improved) {
  if (absl::Status mode = CheckMode(); !mode.ok()) return mode;
  if (model_state >= plan_->model().num_states()) {
    return absl::InvalidArgumentError(
        absl::StrCat("state ", model_state, " is out of range (the model has ",
                     plan_->model().num_states(), " states)"));
  }
  if (aim != kNoLocalNode && (aim < 0 || aim >= plan_->regions().num_nodes())) {
    return absl::InvalidArgumentError(absl::StrCat("aim ", aim, " is not a node"));
  }
  absl::StatusOr<StateIndex> v = plan_->ProductState(model_state, automaton_state);
  if (!v.ok()) return v.status();
  // Deciding again at the same state with the committed rule as the last decision keeps
  // that rule (it applied here), so the answer is the one given before.
  Decision committed;
  committed.rule = rule;
  committed.aim = aim;
  last_ = committed;
  Decision d = Decide(*v, /*improved=*/false, /*force_replan=*/false);
  if (d.rule != rule || d.aim != aim) {
    last_.reset();
    return absl::FailedPreconditionError(absl::StrCat(
        "the committed rule ", RuleName(rule), " does not apply at the restored state"));
  }
  d.improved = improved;
  d.replanned = false;
  last_ = d;
  return *last_;
}

absl::StatusOr<Decision> Executor::Observe(mdp::StateIndex next,
                                           const std::string& action) {
  if (absl::Status mode = CheckMode(); !mode.ok()) return mode;
  if (!last_.has_value()) {
    return absl::FailedPreconditionError(
        "the executor has not started: call Start first");
  }
  const mdp::Mdp& m = plan_->model();
  if (next >= m.num_states()) {
    return absl::InvalidArgumentError(absl::StrCat("observed state ", next,
                                                   " is out of range (the model has ",
                                                   m.num_states(), " states)"));
  }
  const mdp::StateIndex s = last_->model_state;
  bool known = action.empty();
  bool possible = false;
  for (mdp::ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
    if (!action.empty() && m.action(c) != action) continue;
    known = true;
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      possible = possible || m.successor(t) == next;
    }
  }
  if (!known) {
    return absl::InvalidArgumentError(absl::StrCat(
        "state ", m.StateName(s), " has no action `", QuoteExcerpt(action), "`"));
  }
  if (!possible) {
    return absl::FailedPreconditionError(absl::StrCat(
        "impossible observation: the model gives ", m.StateName(next),
        " probability 0 after ",
        action.empty() ? std::string("any action")
                       : absl::StrCat("`", QuoteExcerpt(action), "`"),
        " from ", m.StateName(s), " (re-synchronise the robot if it was moved)"));
  }
  const uint32_t q = plan_->Step(last_->automaton_state, next);
  absl::StatusOr<StateIndex> v = plan_->ProductState(next, q);
  if (!v.ok()) return v.status();  // not reachable: impossible for a possible step
  const bool improved = plan_->regions().Improves(last_->product_state, *v);
  last_ = Decide(*v, improved, /*force_replan=*/false);
  return *last_;
}

// Any node of MP(Z_v) is a sound aim; under completion `incomparable` "nothing
// satisfied" can be one of them, beside nodes that satisfy something. The fallback
// then aims at the first node that satisfies an outcome: securing something the user
// named is the choice a user expects among incomparable options (architecture.md).
int Executor::FallbackAim(const std::vector<int>& mp) const {
  for (int n : mp) {
    if (!plan_->automaton().node(plan_->regions().nodes[n]).IsBottom()) return n;
  }
  return mp.front();
}

Decision Executor::Decide(StateIndex v, bool improved, bool force_replan) {
  const Plan& plan = *plan_;
  const NodeRegions& regions = plan.regions();
  const ImprovementSolution& imp = plan.improvement();
  const mdp::GraphView pm = plan.product().graph();
  Decision d;
  d.product_state = v;
  d.model_state = plan.product().model_state[v];
  d.automaton_state = plan.product().automaton_state[v];
  d.node = regions.node_of_state[v];
  d.mp = regions.Members(regions.class_mp[regions.class_of_state[v]]);
  d.improved = improved;
  d.guaranteed = imp.guaranteed[v];
  d.possible = imp.possible[v];
  // The nodes an improvement can aim at: better than a node of MP(Z_v) and securable
  // with positive probability without a worsening (the improvement MDP's choices;
  // exactly the nodes with p*_W(v) > 0). A node that only a worsening leads to is no
  // opportunity: SPI and SASI never take the action that risks it.
  for (int w2 = 0; w2 < regions.num_nodes(); ++w2) {
    if (!imp.securable[size_t(w2)].Test(v)) continue;
    for (int w1 : d.mp) {
      if (regions.Better(w2, w1)) {
        d.improvement_targets.push_back(w2);
        break;
      }
    }
  }
  const bool allow_positive = mode_ != Mode::kAlmostSureOnly;
  const MaxReachabilityResult* probability = plan.improvement_probability();
  if (probability != nullptr) d.improvement_probability = probability->lo[v];
  // Does the committed rule still apply?
  bool keep = !force_replan && !improved && last_.has_value();
  if (keep) {
    switch (last_->rule) {
      case Rule::kSasi:
        keep = imp.sasi.region.Test(v);
        break;
      case Rule::kSpi:
        keep = allow_positive && imp.spi.region.Test(v);
        break;
      case Rule::kAlmostSure:
        keep = regions.almost_sure[last_->aim].region.Test(v);
        break;
      case Rule::kNoWinningAction:
        keep = false;
        break;
    }
  }
  d.replanned = !keep;
  if (keep) {
    d.rule = last_->rule;
    d.aim = last_->aim;
  } else if (imp.sasi.region.Test(v)) {
    d.rule = Rule::kSasi;
  } else if (allow_positive && imp.spi.region.Test(v)) {
    d.rule = Rule::kSpi;
  } else if (!d.mp.empty()) {
    d.rule = Rule::kAlmostSure;
    // Keep aiming at the same node while it stays most preferred.
    const bool same = last_.has_value() && last_->aim != kNoLocalNode &&
                      std::find(d.mp.begin(), d.mp.end(), last_->aim) != d.mp.end();
    d.aim = same ? last_->aim : FallbackAim(d.mp);
  } else {
    d.rule = Rule::kNoWinningAction;
  }

  std::vector<ChoiceIndex> product_choices;
  ChoiceIndex canonical = kNoChoice;
  auto collect = [&](const Bitset& allowed) {
    for (ChoiceIndex c = pm.choice_begin(v); c < pm.choice_end(v); ++c) {
      if (allowed.Test(c)) product_choices.push_back(c);
    }
  };
  const std::string mp_name =
      plan.NodeSetName(regions.class_mp[regions.class_of_state[v]]);
  std::vector<std::string> targets;
  for (int w : d.improvement_targets) targets.push_back(plan.NodeName(w));
  const std::string target_names = absl::StrCat("[", absl::StrJoin(targets, ", "), "]");
  // Improvement is judged step by step (over what the state left secured), and the
  // preference graph's order is not transitive: a chain of steps that never worsen
  // can lead to an improvement over a node secured on the way that beats nothing
  // secured here. Then no better node is in sight, and the rationale says so instead
  // of naming an empty list.
  const std::string towards =
      d.improvement_targets.empty()
          ? absl::StrCat(" (over a node secured on the way, not over ", mp_name,
                         ": no node better than ", mp_name,
                         " can be secured without a worsening)")
          : absl::StrCat(" over ", mp_name, " (towards one of ", target_names, ")");
  switch (d.rule) {
    case Rule::kSasi:
      collect(imp.sasi.permissive);
      canonical = imp.sasi.strategy[v];
      d.explanation = absl::StrCat("SASI: these actions make an improvement", towards,
                                   " with probability 1 and never a worsening");
      break;
    case Rule::kSpi:
      if (mode_ == Mode::kMaxProbability) {
        // The max-probability strategy's choice: it attains p* (within epsilon) and,
        // inside an end component, walks out of it instead of circling.
        canonical = probability->strategy[v];
        product_choices.push_back(canonical);
        d.explanation = absl::StrCat(
            "SPI (max-probability): improvement", towards, " with probability in ",
            OutwardInterval(probability->lo[v], probability->hi[v]),
            ", the best available, and never a worsening; SASI undefined");
        break;
      }
      collect(imp.spi.permissive);
      canonical = imp.spi.strategy[v];
      d.explanation =
          absl::StrCat("SPI: no improvement is sure, but these actions make one", towards,
                       " with positive probability and never a worsening");
      break;
    case Rule::kAlmostSure: {
      const ReachabilityResult& as = regions.almost_sure[d.aim];
      if (regions.node_of_state[v] == d.aim) {
        collect(imp.enabled);  // reached: keep it, avoid worsening
        d.explanation = absl::StrCat("almost-sure: ", plan.NodeName(d.aim),
                                     " is reached and no improvement can be made; any "
                                     "action that is not a worsening keeps it");
      } else {
        collect(as.permissive);
        canonical = as.strategy[v];
        d.explanation = absl::StrCat(
            "almost-sure: no improvement is ", allow_positive ? "possible" : "sure",
            "; these actions reach ", plan.NodeName(d.aim),
            " (most preferred of what can be secured: ", mp_name, ") with probability 1");
      }
      break;
    }
    case Rule::kNoWinningAction:
      for (ChoiceIndex c = pm.choice_begin(v); c < pm.choice_end(v); ++c) {
        product_choices.push_back(c);
      }
      d.explanation = "no winning action: no node can be secured from here";
      break;
  }
  bool any_enabled = false;
  for (ChoiceIndex c = pm.choice_begin(v); c < pm.choice_end(v); ++c) {
    any_enabled = any_enabled || imp.enabled.Test(c);
  }
  if (product_choices.empty()) {
    // Only at a reached node where every action is a worsening: one must still be
    // played, and the rationale must not promise what it cannot keep.
    for (ChoiceIndex c = pm.choice_begin(v); c < pm.choice_end(v); ++c) {
      product_choices.push_back(c);
    }
    d.explanation = absl::StrCat(
        RuleName(d.rule), ": ", d.aim != kNoLocalNode ? plan.NodeName(d.aim) : mp_name,
        " is reached, but every action here is a worsening (each may lose a node of ",
        mp_name, "): all are allowed");
  } else if (d.rule == Rule::kAlmostSure &&
             std::none_of(product_choices.begin(), product_choices.end(),
                          [&](ChoiceIndex c) { return imp.enabled.Test(c); })) {
    // Securing the aim can take a worsening: it may lose another node of MP(Z_v)
    // (incomparable to the aim) to one that node beats.
    absl::StrAppend(&d.explanation,
                    any_enabled ? "; each of these actions may be a worsening"
                                : "; every action here is a worsening, so one is played");
  }
  if (canonical == kNoChoice) canonical = product_choices.front();
  const mdp::Mdp& m = plan.model();
  for (ChoiceIndex c : product_choices) {
    d.choices.push_back(plan.ModelChoice(c));
    d.actions.push_back(m.action(d.choices.back()));
  }
  d.action = m.action(plan.ModelChoice(canonical));
  if (improved) d.explanation = "improvement! " + d.explanation;
  return d;
}

}  // namespace opportune::planning
