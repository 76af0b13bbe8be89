// Gridworlds: the dynamics of the paper notes, section 7, checked against a direct
// reading of the rules on thousands of random grids (states found by their x, y and
// battery values, not by the generator's numbering); hand-made cases for each rule;
// the config's round trip; and malformed configs rejected with line and reason.
#include "core/mdp/gridworld.h"

#include <map>
#include <random>
#include <set>
#include <string>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "core/mdp/json_format.h"
#include "core/mdp/prism_explicit.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace opportune::mdp {
namespace {

using ::testing::HasSubstr;
using Outcome = std::map<std::tuple<int, int, int>, double>;  // (x, y, battery) -> p

// The distribution of one choice, keyed by valuation.
Outcome Distribution(const Mdp& m, ChoiceIndex c) {
  Outcome out;
  for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
    absl::Span<const int32_t> v = m.valuation(m.successor(t));
    out[{v[0], v[1], v.size() > 2 ? v[2] : 0}] += m.probability(t);
  }
  return out;
}

// The choice of `action` at (x, y, battery), or -1.
int64_t ChoiceOf(const Mdp& m, StateIndex s, absl::string_view action) {
  for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
    if (m.action(c) == action) return c;
  }
  return -1;
}

// The rules as the notes state them, on coordinates.
struct Rules {
  const GridworldSpec& spec;
  bool Free(int x, int y) const {
    if (x < 0 || y < 0 || x >= spec.width || y >= spec.height) return false;
    for (Cell o : spec.obstacles) {
      if (o.x == x && o.y == y) return false;
    }
    return true;
  }
  const StochasticCell* Arrows(int x, int y) const {
    for (const StochasticCell& s : spec.stochastic) {
      if (s.cell.x == x && s.cell.y == y) return &s;
    }
    return nullptr;
  }
  Outcome Move(int x, int y, int b, int dx, int dy) const {
    const int after = spec.battery_capacity < 0 ? 0 : b - spec.move_cost;
    Outcome out;
    if (!Free(x + dx, y + dy)) {
      out[{x, y, after}] = 1;  // bounced off a wall or an obstacle
      return out;
    }
    const int ex = x + dx;
    const int ey = y + dy;
    const StochasticCell* arrows = Arrows(ex, ey);
    double stay = 1;
    if (arrows != nullptr) {
      for (const Push& p : arrows->pushes) {
        const int px = ex + (p.direction == Direction::kEast   ? 1
                             : p.direction == Direction::kWest ? -1
                                                               : 0);
        const int py = ey + (p.direction == Direction::kNorth   ? 1
                             : p.direction == Direction::kSouth ? -1
                                                                : 0);
        if (Free(px, py)) {
          out[{px, py, after}] += p.probability;
          stay -= p.probability;
        }
      }
    }
    if (stay > 1e-12) out[{ex, ey, after}] += stay;
    return out;
  }
};

GridworldSpec RandomSpec(std::mt19937& rng) {
  auto pick = [&](int lo, int hi) { return std::uniform_int_distribution(lo, hi)(rng); };
  GridworldSpec spec;
  spec.width = pick(1, 5);
  spec.height = pick(1, 5);
  spec.battery_capacity = pick(-1, 3);
  spec.move_cost = pick(0, 2);
  std::vector<Cell> cells;
  for (int y = 0; y < spec.height; ++y) {
    for (int x = 0; x < spec.width; ++x) cells.push_back({x, y});
  }
  std::shuffle(cells.begin(), cells.end(), rng);
  const size_t obstacles = static_cast<size_t>(pick(0, int(cells.size()) - 1));
  spec.obstacles.assign(cells.begin(), cells.begin() + obstacles);
  cells.erase(cells.begin(), cells.begin() + obstacles);
  for (Cell c : cells) {
    if (pick(0, 2) != 0) continue;
    StochasticCell sc{c, {}};
    double left = 1;
    for (Direction d : kDirections) {
      if (pick(0, 1) == 0) continue;
      const double p = left * std::uniform_real_distribution(0.05, 0.6)(rng);
      sc.pushes.push_back({d, p});
      left -= p;
    }
    if (!sc.pushes.empty()) spec.stochastic.push_back(sc);
  }
  for (int r = pick(0, 3); r > 0; --r) {
    Region region{absl::StrCat("r", r), {}};
    for (Cell c : cells) {
      if (pick(0, 2) == 0) region.cells.push_back(c);
    }
    spec.regions.push_back(region);
  }
  if (pick(0, 1) == 0) spec.starts.push_back({cells[0], -1});
  return spec;
}

TEST(Gridworld, RandomGridsFollowTheRules) {
  std::mt19937 rng(20261214);
  size_t checked_choices = 0;
  for (int round = 0; round < 3000; ++round) {
    const GridworldSpec spec = RandomSpec(rng);
    absl::StatusOr<Mdp> m = BuildGridworld(spec);
    ASSERT_TRUE(m.ok()) << m.status() << "\n" << GridworldToText(spec);
    const Rules rules{spec};
    const bool battery = spec.battery_capacity >= 0;
    size_t free = 0;
    for (int y = 0; y < spec.height; ++y) {
      for (int x = 0; x < spec.width; ++x) free += rules.Free(x, y) ? 1 : 0;
    }
    const int levels = battery ? spec.battery_capacity + 1 : 1;
    ASSERT_EQ(m->num_states(), free * size_t(levels));
    for (int y = 0; y < spec.height; ++y) {
      for (int x = 0; x < spec.width; ++x) {
        if (!rules.Free(x, y)) continue;
        for (int b = 0; b < levels; ++b) {
          std::vector<int32_t> v = {x, y};
          if (battery) v.push_back(b);
          absl::StatusOr<StateIndex> s = m->FindState(v);
          ASSERT_TRUE(s.ok()) << s.status();
          Label label = 0;
          for (size_t r = 0; r < spec.regions.size(); ++r) {
            for (Cell c : spec.regions[r].cells) {
              if (c.x == x && c.y == y) label |= Label{1} << r;
            }
          }
          EXPECT_EQ(m->label(*s), label);
          if (battery && b < spec.move_cost) {  // the robot cannot move
            ASSERT_EQ(m->choice_end(*s) - m->choice_begin(*s), 1u);
            EXPECT_EQ(m->action(m->choice_begin(*s)), "idle");
            EXPECT_EQ(Distribution(*m, m->choice_begin(*s)), (Outcome{{{x, y, b}, 1.0}}));
            continue;
          }
          ASSERT_EQ(m->choice_end(*s) - m->choice_begin(*s), 4u);
          const std::pair<int, int> offsets[] = {{0, 1}, {1, 0}, {0, -1}, {-1, 0}};
          const char* names[] = {"north", "east", "south", "west"};
          for (int d = 0; d < 4; ++d) {
            const int64_t c = ChoiceOf(*m, *s, names[d]);
            ASSERT_GE(c, 0);
            const Outcome got = Distribution(*m, ChoiceIndex(c));
            const Outcome want = rules.Move(x, y, b, offsets[d].first, offsets[d].second);
            ASSERT_EQ(got.size(), want.size()) << GridworldToText(spec);
            for (const auto& [key, p] : want) {
              ASSERT_TRUE(got.contains(key)) << GridworldToText(spec);
              EXPECT_NEAR(got.at(key), p, 1e-12);
            }
            ++checked_choices;
          }
        }
      }
    }
    // Initial states: the listed start, or every free cell with a full battery.
    std::set<StateIndex> initial(m->initial_states().begin(), m->initial_states().end());
    EXPECT_EQ(initial.size(), m->initial_states().size());
    EXPECT_EQ(initial.size(), spec.starts.empty() ? free : 1);
    for (StateIndex s : initial) {
      if (battery) {
        EXPECT_EQ(m->valuation(s)[2], spec.battery_capacity);
      }
    }
    // The config text reads back to the same model.
    absl::StatusOr<GridworldSpec> again = ParseGridworld(GridworldToText(spec));
    ASSERT_TRUE(again.ok()) << again.status();
    absl::StatusOr<Mdp> rebuilt = BuildGridworld(*again);
    ASSERT_TRUE(rebuilt.ok()) << rebuilt.status();
    EXPECT_EQ(MdpToJson(*rebuilt), MdpToJson(*m));
  }
  EXPECT_GT(checked_choices, 50000u);
}

absl::StatusOr<Mdp> Build(absl::string_view text) {
  absl::StatusOr<GridworldSpec> spec = ParseGridworld(text, "g.grid");
  if (!spec.ok()) return spec.status();
  return BuildGridworld(*spec);
}

Outcome At(const Mdp& m, std::vector<int32_t> state, absl::string_view action) {
  absl::StatusOr<StateIndex> s = m.FindState(state);
  EXPECT_TRUE(s.ok()) << s.status();
  if (!s.ok()) return {};
  const int64_t c = ChoiceOf(m, *s, action);
  EXPECT_GE(c, 0) << action;
  return c < 0 ? Outcome{} : Distribution(m, ChoiceIndex(c));
}

TEST(Gridworld, EachRuleOnAHandMadeGrid) {
  // 3 x 3, obstacle in the middle, battery 2:
  //   y=2  .  >  .        (1,2) pushes East or West
  //   y=1  .  #  .
  //   y=0  .  ^  .        (1,0) pushes North (into the obstacle) or East
  absl::StatusOr<Mdp> m = Build(
      "size 3 3\nbattery 2\nobstacle 1,1\n"
      "stochastic 1,2 stay 0.5 E 0.25 W 0.25\n"
      "stochastic 1,0 N E   # uniform: stay, N, E a third each\n"
      "region A 0,0\nregion B 2,2 2,0\nstart 0,0\n");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_states(), 8u * 3u);
  EXPECT_EQ(m->variables(), (std::vector<std::string>{"x", "y", "battery"}));
  EXPECT_EQ(m->initial_states().size(), 1u);
  EXPECT_EQ(m->StateName(m->initial_states()[0]), "(x=0,y=0,battery=2)");
  // Walls and obstacles bounce, and the action still costs a unit.
  EXPECT_EQ(At(*m, {0, 0, 2}, "west"), (Outcome{{{0, 0, 1}, 1.0}}));
  EXPECT_EQ(At(*m, {1, 2, 2}, "south"), (Outcome{{{1, 2, 1}, 1.0}}));
  // A plain cell keeps the robot.
  EXPECT_EQ(At(*m, {0, 0, 2}, "north"), (Outcome{{{0, 1, 1}, 1.0}}));
  // A stochastic cell: stay or pushed; a push into the obstacle stays (1/3 + 1/3).
  const Outcome east = At(*m, {0, 0, 2}, "east");
  ASSERT_EQ(east.size(), 2u);
  EXPECT_NEAR(east.at({1, 0, 1}), 2.0 / 3, 1e-12);
  EXPECT_NEAR(east.at({2, 0, 1}), 1.0 / 3, 1e-12);
  const Outcome across = At(*m, {0, 2, 1}, "east");
  ASSERT_EQ(across.size(), 3u);
  EXPECT_DOUBLE_EQ(across.at({1, 2, 0}), 0.5);
  EXPECT_DOUBLE_EQ(across.at({2, 2, 0}), 0.25);
  EXPECT_DOUBLE_EQ(across.at({0, 2, 0}), 0.25);  // pushed back West
  // Pushes do not chain, and bouncing is not entering: no push at the start cell.
  EXPECT_EQ(At(*m, {1, 0, 2}, "north"), (Outcome{{{1, 0, 1}, 1.0}}));
  // An empty battery: one action, idle.
  EXPECT_EQ(At(*m, {2, 2, 0}, "idle"), (Outcome{{{2, 2, 0}, 1.0}}));
  absl::StatusOr<StateIndex> empty = m->FindState(std::vector<int32_t>{2, 2, 0});
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(m->choice_end(*empty) - m->choice_begin(*empty), 1u);
  // Labels come from the cell.
  EXPECT_EQ(m->label(*m->FindState(std::vector<int32_t>{2, 0, 1})), Label{0b10});
  EXPECT_EQ(m->label(*m->FindState(std::vector<int32_t>{0, 0, 0})), Label{0b01});
  EXPECT_THAT(m->FindState(std::vector<int32_t>{1, 1, 0}).status().message(),
              HasSubstr("no state (x=1,y=1,battery=0)"));
}

TEST(Gridworld, NoBatteryMeansCellsAreStates) {
  absl::StatusOr<Mdp> m = Build("size 4 1\nregion goal 3,0\n");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_states(), 4u);
  EXPECT_EQ(m->initial_states().size(), 4u);
  EXPECT_EQ(m->variables(), (std::vector<std::string>{"x", "y"}));
  EXPECT_EQ(At(*m, {1, 0}, "east"), (Outcome{{{2, 0, 0}, 1.0}}));
}

TEST(Gridworld, HigherCostsLeaveTheRobotStuckEarlier) {
  absl::StatusOr<Mdp> m = Build("size 2 1\nbattery 3\ncost 2\n");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(At(*m, {0, 0, 3}, "east"), (Outcome{{{1, 0, 1}, 1.0}}));
  EXPECT_EQ(At(*m, {1, 0, 1}, "idle"), (Outcome{{{1, 0, 1}, 1.0}}));
}

TEST(Gridworld, ModelsConvertToJsonAndPrismAndBack) {
  absl::StatusOr<Mdp> m =
      Build("size 3 2\nbattery 2\nobstacle 1,1\nstochastic 1,0 N E\nregion A 0,0\n");
  ASSERT_TRUE(m.ok()) << m.status();
  absl::StatusOr<Mdp> from_json = ParseMdpJson(MdpToJson(*m));
  ASSERT_TRUE(from_json.ok()) << from_json.status();
  EXPECT_EQ(MdpToJson(*from_json), MdpToJson(*m));
  const PrismFiles prism = MdpToPrismExplicit(*m);
  absl::StatusOr<Mdp> from_prism = ParsePrismExplicit(prism.tra, prism.lab, prism.sta);
  ASSERT_TRUE(from_prism.ok()) << from_prism.status();
  EXPECT_EQ(from_prism->num_transitions(), m->num_transitions());
  EXPECT_EQ(from_prism->variables(), m->variables());
  EXPECT_EQ(from_prism->initial_states(), m->initial_states());
  // PRISM adds its `init` label; everything else is the same model.
  for (StateIndex s = 0; s < m->num_states(); ++s) {
    EXPECT_EQ(from_prism->StateName(s), m->StateName(s));
    EXPECT_EQ(from_prism->label(s) >> 1, m->label(s));
    for (ChoiceIndex c = m->choice_begin(s); c < m->choice_end(s); ++c) {
      EXPECT_EQ(from_prism->action(c), m->action(c));
      for (size_t t = m->transition_begin(c); t < m->transition_end(c); ++t) {
        EXPECT_EQ(from_prism->successor(t), m->successor(t));
        EXPECT_EQ(from_prism->probability(t), m->probability(t));  // exact
      }
    }
  }
}

TEST(Gridworld, MalformedConfigsAreRejectedPrecisely) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"battery 2\n", "g.grid: no `size WIDTH HEIGHT` line"},
      {"size 3\n", "g.grid:1: expected `size WIDTH HEIGHT`"},
      {"size 3 3\nsize 3 3\n", "g.grid:2: `size` is given twice"},
      {"size 0 3\n", "the grid is 0 x 3"},
      {"size 3 3\nbattery -1\n", "g.grid:2: expected `battery CAPACITY`"},
      {"size 3 3\ncost x\n", "g.grid:2: expected `cost UNITS`"},
      {"size 3 3\nwall 1,1\n", "g.grid:2: unknown keyword `wall`"},
      {"size 3 3\nobstacle 1;1\n", "g.grid:2: expected a cell `x,y`"},
      {"size 3 3\nobstacle 3..1,0\n", "expected a cell"},
      {"size 3 3\nobstacle\n", "expected at least one cell"},
      {"size 3 3\nobstacle 3,0\n", "obstacle: cell 3,0 is outside the 3 x 3 grid"},
      {"size 3 3\nobstacle 1,1 1,1\n", "obstacle 1,1 is given twice"},
      {"size 1 1\nobstacle 0,0\n", "every cell is an obstacle"},
      {"size 3 3\nstochastic 1,1\n", "g.grid:2: expected the directions"},
      {"size 3 3\nstochastic 1,1 up\n",
       "expected a direction (N, E, S, W) but found `up`"},
      {"size 3 3\nstochastic 1,1 N 0.5 E\n", "expected a probability after `E`"},
      {"size 3 3\nstochastic 1,1 stay 0.5 N 0.2\n",
       "g.grid:2: the probabilities sum to 0.7"},
      {"size 3 3\nstochastic 1,1 N 0.7 E 0.6\n", "push probabilities sum to 1.3 > 1"},
      {"size 3 3\nstochastic 1,1 N 0\n", "probability 0 of north is not in (0, 1]"},
      {"size 3 3\nstochastic 1,1 N N\n", "direction north is given twice"},
      {"size 3 3\nstochastic 1,1 N\nstochastic 1,1 E\n",
       "stochastic cell 1,1 is given twice"},
      {"size 3 3\nobstacle 1,1\nstochastic 1,1 N\n",
       "stochastic: cell 1,1 is an obstacle"},
      {"size 3 3\nregion 9a 0,0\n", "g.grid:2: expected `region NAME CELL...`"},
      {"size 3 3\nregion\n", "expected `region NAME CELL...`"},
      {"size 3 3\nregion A 0,0,0\n", "expected a cell `x,y`"},
      {"size 3 3\nregion A 0,0\nregion A 1,0\n", "region A is given twice"},
      {"size 3 3\nobstacle 0,0\nregion A 0,0\n", "region A: cell 0,0 is an obstacle"},
      {"size 3 3\nstart 0,0 battery 1\n",
       "a battery level is given but the grid has no battery"},
      {"size 3 3\nbattery 2\nstart 0,0 battery 3\n", "battery 3 exceeds the capacity 2"},
      {"size 3 3\nstart 0,0 0,0\n", "start 0,0 is given twice"},
      {"size 3 3\nstart 5,5\n", "start: cell 5,5 is outside"},
      {"size 100000 100000\n", "more than 134217728 states"},
      {"size 3 3\nobstacle 0..100000,0..100000\n", "is too large"},
  };
  for (const auto& [text, mentions] : cases) {
    absl::StatusOr<Mdp> m = Build(text);
    ASSERT_FALSE(m.ok()) << text;
    EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_THAT(m.status().message(), HasSubstr(mentions)) << text;
  }
}

}  // namespace
}  // namespace opportune::mdp
