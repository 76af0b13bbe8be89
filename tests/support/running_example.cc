#include "tests/support/running_example.h"

#include <algorithm>
#include <set>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "core/planning/qualitative.h"
#include "core/preferences/specification.h"

namespace opportune::testing {
namespace {

using planning::Plan;
using planning::StateIndex;
using Cell3 = std::tuple<int, int, int>;  // x, y, battery

class Checker {
 public:
  explicit Checker(const Plan& plan) : plan_(plan), pred_(plan.product().graph()) {}

  // The product state of a fresh start at (x, y) with `battery` units, or -1.
  int64_t Fresh(int x, int y, int battery) const {
    absl::StatusOr<mdp::StateIndex> s =
        plan_.model().FindState(std::vector<int32_t>{x, y, battery});
    if (!s.ok()) return -1;
    absl::StatusOr<StateIndex> v = plan_.StartState(*s);
    return v.ok() ? int64_t{*v} : -1;
  }

  // Some outcome named in `labels` is satisfied almost surely from v.
  bool AlmostSure(int64_t v, std::vector<std::string> labels) const {
    if (v < 0) return false;
    const auto& order = plan_.automaton().order();
    preferences::OutcomeSet wanted = 0;
    for (int i = 0; i < order.size(); ++i) {
      if (std::find(labels.begin(), labels.end(), order.outcome(i).Label()) !=
          labels.end()) {
        wanted |= preferences::OutcomeSet{1} << i;
      }
    }
    const planning::Product& p = plan_.product();
    const Bitset target = planning::ProductStatesWhere(
        p, [&](uint32_t q) { return (plan_.automaton().Satisfied(q) & wanted) != 0; });
    const planning::ReachabilityQuery q{&target, nullptr, nullptr, nullptr};
    return planning::AlmostSureRegion(p.graph(), pred_, q).region.Test(StateIndex(v));
  }

  // The product choice of `action` at v, or -1.
  int64_t Choice(int64_t v, const std::string& action) const {
    if (v < 0) return -1;
    const mdp::GraphView m = plan_.product().graph();
    for (planning::ChoiceIndex c = m.choice_begin(StateIndex(v));
         c < m.choice_end(StateIndex(v)); ++c) {
      if (plan_.model().action(plan_.ModelChoice(c)) == action) return c;
    }
    return -1;
  }

  bool InSasi(int64_t v, const std::string& action) const {
    const int64_t c = Choice(v, action);
    const auto& sasi = plan_.improvement().sasi;
    return c >= 0 && sasi.region.Test(StateIndex(v)) &&
           sasi.permissive.Test(planning::ChoiceIndex(c));
  }
  bool InSpi(int64_t v, const std::string& action) const {
    const int64_t c = Choice(v, action);
    const auto& spi = plan_.improvement().spi;
    return c >= 0 && spi.region.Test(StateIndex(v)) &&
           spi.permissive.Test(planning::ChoiceIndex(c));
  }
  bool SasiDefined(int64_t v) const {
    return v >= 0 && plan_.improvement().sasi.region.Test(StateIndex(v));
  }

  // Successors of `action` at v: (x, y, battery) -> product state.
  std::vector<std::pair<Cell3, StateIndex>> Successors(int64_t v,
                                                       const std::string& action) const {
    std::vector<std::pair<Cell3, StateIndex>> out;
    const int64_t c = Choice(v, action);
    if (c < 0) return out;
    const mdp::GraphView m = plan_.product().graph();
    for (size_t t = m.transition_begin(planning::ChoiceIndex(c));
         t < m.transition_end(planning::ChoiceIndex(c)); ++t) {
      const StateIndex w = m.successor(t);
      const auto values = plan_.model().valuation(plan_.product().model_state[w]);
      out.push_back({Cell3{values[0], values[1], values[2]}, w});
    }
    return out;
  }

  const Plan& plan() const { return plan_; }

 private:
  const Plan& plan_;
  planning::Predecessors pred_;
};

std::set<Cell3> Cells(const std::vector<std::pair<Cell3, StateIndex>>& successors) {
  std::set<Cell3> cells;
  for (const auto& [cell, v] : successors) cells.insert(cell);
  return cells;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const preferences::PreferenceAutomaton>> AutomatonOf(
    const std::string& spec_text) {
  absl::StatusOr<preferences::Specification> spec =
      preferences::ParseSpecification(spec_text);
  if (!spec.ok()) return spec.status();
  absl::StatusOr<preferences::PreferenceOrder> order =
      preferences::BuildPreferenceOrder(*spec);
  if (!order.ok()) return order.status();
  return preferences::PreferenceAutomaton::Build(
      std::make_shared<const preferences::PreferenceOrder>(*order));
}

absl::StatusOr<std::shared_ptr<const planning::Plan>> SolveFromEverywhere(
    std::shared_ptr<const mdp::Mdp> model,
    std::shared_ptr<const preferences::PreferenceAutomaton> automaton,
    planning::SolveOptions options) {
  options.starts.clear();
  for (mdp::StateIndex s = 0; s < model->num_states(); ++s) options.starts.push_back(s);
  return planning::Plan::Solve(std::move(model), std::move(automaton), options);
}

std::vector<Claim> RunningExampleClaims(const planning::Plan& po1,
                                        const planning::Plan& po2) {
  std::vector<Claim> claims;
  auto claim = [&](std::string what, bool holds) {
    claims.push_back(Claim{std::move(what), holds});
  };
  {
    const Checker c(po1);
    const int64_t v4 = c.Fresh(2, 1, 4);
    claim("PO1, (2,1) with 4 units: B is not almost-surely reachable alone",
          v4 >= 0 && !c.AlmostSure(v4, {"B"}));
    claim("PO1, (2,1) with 4 units: E is not almost-surely reachable alone",
          v4 >= 0 && !c.AlmostSure(v4, {"E"}));
    claim("PO1, (2,1) with 4 units: one of B, E is almost-surely reachable",
          c.AlmostSure(v4, {"B", "E"}));
    claim("PO1, (2,1) with 4 units: West is SASI", c.InSasi(v4, "west"));
    const int64_t v2 = c.Fresh(2, 1, 2);
    claim("PO1, (2,1) with 2 units: none of A, B, E is almost-surely reachable",
          v2 >= 0 && !c.AlmostSure(v2, {"A"}) && !c.AlmostSure(v2, {"B"}) &&
              !c.AlmostSure(v2, {"E"}));
    claim("PO1, (2,1) with 2 units: SASI is undefined", v2 >= 0 && !c.SasiDefined(v2));
    claim("PO1, (2,1) with 2 units: West is SPI", c.InSpi(v2, "west"));
    const auto west = c.Successors(v2, "west");
    const std::set<Cell3> cells = Cells(west);
    claim(
        "PO1, (2,1) with 2 units: West leads to (1,2) and to (1,0) with 1 unit left, "
        "each with positive probability",
        cells.contains(Cell3{1, 2, 1}) && cells.contains(Cell3{1, 0, 1}));
    bool from_both = !west.empty();
    int found = 0;
    for (const auto& [cell, w] : west) {
      if (cell != Cell3{1, 2, 1} && cell != Cell3{1, 0, 1}) continue;
      ++found;
      from_both = from_both && (c.AlmostSure(w, {"B"}) || c.AlmostSure(w, {"E"}));
    }
    claim("PO1: from (1,2) and from (1,0) with 1 unit, B or E is almost-surely reachable",
          from_both && found == 2);
  }
  {
    const Checker c(po2);
    const int64_t v4 = c.Fresh(2, 1, 4);
    claim("PO2, (2,1) with 4 units: A is almost-surely reachable",
          c.AlmostSure(v4, {"A"}));
    claim("PO2, (2,1) with 4 units: none of B, C, D, F is almost-surely reachable",
          v4 >= 0 && !c.AlmostSure(v4, {"B~C"}) && !c.AlmostSure(v4, {"D"}) &&
              !c.AlmostSure(v4, {"F"}));
    claim("PO2, (2,1) with 4 units: North is SASI", c.InSasi(v4, "north"));
    const auto north = c.Successors(v4, "north");
    claim("PO2, (2,1) with 4 units: North leads to (1,2), (2,2) and (2,3) with 3 units",
          Cells(north) == std::set<Cell3>{{1, 2, 3}, {2, 2, 3}, {2, 3, 3}});
    bool each = !north.empty();
    for (const auto& [cell, w] : north) {
      each = each && (c.AlmostSure(w, {"B~C"}) || c.AlmostSure(w, {"D"}) ||
                      c.AlmostSure(w, {"F"}));
    }
    claim("PO2: from each of them one of B, C, D, F is almost-surely reachable", each);
    const int64_t u = c.Fresh(2, 3, 3);
    claim("PO2, (2,3) with 3 units: C is almost-surely reachable, A, D and F are not",
          u >= 0 && c.AlmostSure(u, {"B~C"}) && !c.AlmostSure(u, {"A"}) &&
              !c.AlmostSure(u, {"D"}) && !c.AlmostSure(u, {"F"}));
    claim("PO2, (2,3) with 3 units: North is SASI", c.InSasi(u, "north"));
    bool east_next = false;
    for (const auto& [cell, w] : c.Successors(u, "north")) {
      if (cell == Cell3{2, 4, 2}) east_next = c.InSasi(w, "east");
    }
    claim("PO2: after North, at (2,4) with 2 units, East is SASI", east_next);
    claim("PO2, (2,3) with 3 units: D or F is almost-surely reachable",
          c.AlmostSure(u, {"D", "F"}));
    claim("PO2, (2,1) with 4 units: two improvements in sequence are possible",
          v4 >= 0 && po2.improvement().possible[StateIndex(v4)] >= 2);
  }
  return claims;
}

}  // namespace opportune::testing
