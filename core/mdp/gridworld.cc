#include "core/mdp/gridworld.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <optional>
#include <utility>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/mdp/number_token.h"
#include "core/util/bounded_text.h"

namespace opportune::mdp {
namespace {

// Cells and states are indexed with 32 bits; this bound keeps every count (up to 20
// transitions per state) inside the MDP's 32-bit offsets.
constexpr int64_t kMaxGridStates = int64_t{1} << 27;

constexpr std::array<std::pair<int32_t, int32_t>, 4> kOffsets = {
    {{0, 1}, {1, 0}, {0, -1}, {-1, 0}}};

Cell Step(Cell c, Direction d) {
  const auto [dx, dy] = kOffsets[static_cast<size_t>(d)];
  return Cell{c.x + dx, c.y + dy};
}

std::string CellName(Cell c) { return absl::StrCat(c.x, ",", c.y); }

std::optional<Direction> ParseDirection(absl::string_view token) {
  const std::string t = absl::AsciiStrToLower(token);
  for (Direction d : kDirections) {
    const absl::string_view full = DirectionName(d);
    if (t == full || (t.size() == 1 && t[0] == full[0])) return d;
  }
  return std::nullopt;
}

bool IsIdentifier(absl::string_view s) {
  if (s.empty() || absl::ascii_isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

class Parser {
 public:
  explicit Parser(absl::string_view name) : name_(name) {}

  absl::StatusOr<GridworldSpec> Parse(absl::string_view text) {
    bool have_size = false;
    for (absl::string_view raw : absl::StrSplit(text, '\n')) {
      ++line_;
      const size_t hash = raw.find('#');
      const absl::string_view content = absl::StripAsciiWhitespace(raw.substr(0, hash));
      if (content.empty()) continue;
      std::vector<absl::string_view> t =
          absl::StrSplit(content, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
      const absl::string_view key = t[0];
      absl::Status s;
      if (key == "size") {
        if (have_size) return Error("`size` is given twice");
        have_size = true;
        if (t.size() != 3 || !ParseNumberToken(t[1], spec_.width) ||
            !ParseNumberToken(t[2], spec_.height)) {
          return Error("expected `size WIDTH HEIGHT`");
        }
      } else if (key == "battery") {
        if (t.size() != 2 || !ParseNumberToken(t[1], spec_.battery_capacity) ||
            spec_.battery_capacity < 0) {
          return Error("expected `battery CAPACITY` with a capacity >= 0");
        }
      } else if (key == "cost") {
        if (t.size() != 2 || !ParseNumberToken(t[1], spec_.move_cost) ||
            spec_.move_cost < 0) {
          return Error("expected `cost UNITS` with units >= 0");
        }
      } else if (key == "obstacle" || key == "obstacles") {
        s = Cells(t, 1, t.size(), spec_.obstacles);
      } else if (key == "stochastic") {
        s = Stochastic(t);
      } else if (key == "region") {
        if (t.size() < 2 || !IsIdentifier(t[1])) {
          return Error(
              "expected `region NAME CELL...` with NAME a proposition (letters, digits, "
              "_)");
        }
        Region r{std::string(t[1]), {}};
        if (t.size() > 2) s = Cells(t, 2, t.size(), r.cells);  // may be empty
        spec_.regions.push_back(std::move(r));
      } else if (key == "start") {
        s = Start(t);
      } else {
        return Error(absl::StrCat("unknown keyword `", QuoteExcerpt(key),
                                  "` (expected size, battery, cost, obstacle, "
                                  "stochastic, region or start)"));
      }
      if (!s.ok()) return s;
    }
    if (!have_size) {
      return absl::InvalidArgumentError(
          absl::StrCat(name_, ": no `size WIDTH HEIGHT` line"));
    }
    return std::move(spec_);
  }

 private:
  absl::Status Error(absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(name_, ":", line_, ": ", what));
  }

  // "x,y" where x and y are numbers or ranges a..b.
  absl::Status Cells(const std::vector<absl::string_view>& t, size_t from, size_t to,
                     std::vector<Cell>& out) {
    if (from >= to) return Error("expected at least one cell `x,y`");
    for (size_t i = from; i < to; ++i) {
      std::vector<absl::string_view> xy = absl::StrSplit(t[i], ',');
      std::array<std::array<int32_t, 2>, 2> range{};
      bool ok = xy.size() == 2;
      for (size_t k = 0; ok && k < 2; ++k) {
        const size_t dots = xy[k].find("..");
        if (dots == absl::string_view::npos) {
          ok = ParseNumberToken(xy[k], range[k][0]);
          range[k][1] = range[k][0];
        } else {
          ok = ParseNumberToken(xy[k].substr(0, dots), range[k][0]) &&
               ParseNumberToken(xy[k].substr(dots + 2), range[k][1]) &&
               range[k][0] <= range[k][1];
        }
      }
      if (!ok) {
        return Error(
            absl::StrCat("expected a cell `x,y` (numbers or ranges a..b) but "
                         "found `",
                         QuoteExcerpt(t[i]), "`"));
      }
      // In 64 bits: a range may span all of int32 (and its end may be INT32_MAX, which
      // a 32-bit loop counter would overflow past).
      const int64_t w = int64_t{range[0][1]} - range[0][0] + 1;
      const int64_t h = int64_t{range[1][1]} - range[1][0] + 1;
      if (w > kMaxGridStates || h > kMaxGridStates ||
          w * h > kMaxGridStates - listed_cells_) {
        return Error(absl::StrCat("the range `", QuoteExcerpt(t[i]),
                                  "` is too large (a file may list at most ",
                                  kMaxGridStates, " cells in all)"));
      }
      listed_cells_ += w * h;
      for (int64_t y = range[1][0]; y <= range[1][1]; ++y) {
        for (int64_t x = range[0][0]; x <= range[0][1]; ++x) {
          out.push_back(Cell{static_cast<int32_t>(x), static_cast<int32_t>(y)});
        }
      }
    }
    return absl::OkStatus();
  }

  // stochastic CELL... DIR...              (stay and each direction equally likely)
  // stochastic CELL... [stay P] DIR P ...  (explicit probabilities)
  absl::Status Stochastic(const std::vector<absl::string_view>& t) {
    size_t first_arrow = 1;
    while (first_arrow < t.size() && absl::StrContains(t[first_arrow], ',')) {
      ++first_arrow;
    }
    std::vector<Cell> cells;
    if (absl::Status s = Cells(t, 1, first_arrow, cells); !s.ok()) return s;
    if (first_arrow == t.size()) return Error("expected the directions it pushes to");
    const bool explicit_probabilities =
        t.size() > first_arrow + 1 && !ParseDirection(t[first_arrow + 1]).has_value();
    std::vector<Push> pushes;
    std::optional<double> stay;
    for (size_t i = first_arrow; i < t.size(); ++i) {
      double p = 0;
      if (explicit_probabilities) {
        if (i + 1 >= t.size() || !ParseNumberToken(t[i + 1], p)) {
          return Error(absl::StrCat("expected a probability after `", QuoteExcerpt(t[i]),
                                    "` (give every direction a probability, or none)"));
        }
        // from_chars reads nan and inf too; neither is a probability.
        if (!(p >= 0 && p <= 1)) {
          return Error(absl::StrCat("the probability `", QuoteExcerpt(t[i + 1]), "` of `",
                                    QuoteExcerpt(t[i]), "` is not in [0, 1]"));
        }
      }
      if (explicit_probabilities && absl::AsciiStrToLower(t[i]) == "stay") {
        if (stay.has_value()) return Error("`stay` is given twice");
        stay = p;
      } else {
        const std::optional<Direction> d = ParseDirection(t[i]);
        if (!d.has_value()) {
          return Error(absl::StrCat("expected a direction (N, E, S, W) but found `",
                                    QuoteExcerpt(t[i]), "`"));
        }
        pushes.push_back(Push{*d, p});
      }
      if (explicit_probabilities) ++i;
    }
    if (!explicit_probabilities) {
      for (Push& push : pushes) push.probability = 1.0 / (pushes.size() + 1);
    } else if (stay.has_value()) {
      double sum = *stay;
      for (const Push& push : pushes) sum += push.probability;
      if (std::abs(sum - 1) > kProbabilityTolerance) {
        return Error(absl::StrCat("the probabilities sum to ", sum, ", not 1"));
      }
    }
    for (Cell c : cells) spec_.stochastic.push_back(StochasticCell{c, pushes});
    return absl::OkStatus();
  }

  absl::Status Start(const std::vector<absl::string_view>& t) {
    size_t end = t.size();
    int32_t battery = -1;
    if (t.size() >= 2 && t[t.size() - 2] == "battery") {
      if (!ParseNumberToken(t.back(), battery) || battery < 0) {
        return Error("expected `battery UNITS` with units >= 0");
      }
      end -= 2;
    }
    std::vector<Cell> cells;
    if (absl::Status s = Cells(t, 1, end, cells); !s.ok()) return s;
    for (Cell c : cells) spec_.starts.push_back(GridStart{c, battery});
    return absl::OkStatus();
  }

  std::string name_;
  int line_ = 0;
  int64_t listed_cells_ = 0;  // cells of every list so far (each costs memory)
  GridworldSpec spec_;
};

// The grid as flat arrays indexed by y * width + x.
struct Grid {
  int32_t width;
  int32_t height;
  std::vector<int32_t> rank;        // index among free cells, -1 for obstacles
  std::vector<int32_t> stochastic;  // index into spec.stochastic, or -1
  std::vector<Label> label;
  std::vector<Cell> free_cells;

  bool Inside(Cell c) const {
    return c.x >= 0 && c.y >= 0 && c.x < width && c.y < height;
  }
  size_t Index(Cell c) const { return size_t(c.y) * size_t(width) + size_t(c.x); }
  bool Free(Cell c) const { return Inside(c) && rank[Index(c)] >= 0; }
};

absl::StatusOr<Grid> Validate(const GridworldSpec& spec, size_t max_bytes) {
  if (spec.width < 1 || spec.height < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the grid is ", spec.width, " x ", spec.height, "; both sides must be >= 1"));
  }
  if (spec.battery_capacity < -1 || spec.move_cost < 0) {
    return absl::InvalidArgumentError("battery capacity and cost must be >= 0");
  }
  const int64_t levels =
      spec.battery_capacity < 0 ? 1 : int64_t{spec.battery_capacity} + 1;
  if (int64_t{spec.width} * spec.height * levels > kMaxGridStates) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the gridworld would have more than ", kMaxGridStates, " states (", spec.width,
        " x ", spec.height, " cells x ", levels, " battery levels)"));
  }
  if (spec.regions.size() > 64) {
    return absl::InvalidArgumentError("at most 64 regions are supported");
  }
  {
    // Checked before the grid's own arrays are allocated: every cell a state per level
    // with four choices, one transition each, and up to four more per choice that
    // enters a stochastic cell (from each of its four neighbours).
    const size_t cells = size_t(spec.width) * size_t(spec.height);
    const size_t states = cells * size_t(levels);
    const size_t transitions = 4 * states + 16 * spec.stochastic.size() * size_t(levels);
    const size_t grid_bytes =
        cells * (sizeof(int32_t) * 2 + sizeof(Label) + sizeof(Cell));
    if (absl::Status s = CheckMemoryBudget(
            grid_bytes + EstimateMdpBytes(states, 4 * states, transitions,
                                          spec.battery_capacity < 0 ? 2 : 3),
            max_bytes,
            absl::StrCat("the ", spec.width, " x ", spec.height, " gridworld with ",
                         levels, " battery level", levels == 1 ? "" : "s"));
        !s.ok()) {
      return s;
    }
  }
  Grid g{spec.width, spec.height, {}, {}, {}, {}};
  const size_t cells = size_t(spec.width) * size_t(spec.height);
  g.rank.assign(cells, 0);
  g.stochastic.assign(cells, -1);
  g.label.assign(cells, 0);
  auto check = [&](Cell c, absl::string_view what) -> absl::Status {
    if (!g.Inside(c)) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": cell ", CellName(c),
                                                     " is outside the ", spec.width,
                                                     " x ", spec.height, " grid"));
    }
    if (g.rank[g.Index(c)] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": cell ", CellName(c), " is an obstacle"));
    }
    return absl::OkStatus();
  };
  for (Cell c : spec.obstacles) {
    if (g.Inside(c) && g.rank[g.Index(c)] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("obstacle ", CellName(c), " is given twice"));
    }
    if (absl::Status s = check(c, "obstacle"); !s.ok()) return s;
    g.rank[g.Index(c)] = -1;
  }
  for (size_t i = 0; i < spec.stochastic.size(); ++i) {
    const StochasticCell& sc = spec.stochastic[i];
    const std::string what = absl::StrCat("stochastic cell ", CellName(sc.cell));
    if (absl::Status s = check(sc.cell, "stochastic"); !s.ok()) return s;
    if (g.stochastic[g.Index(sc.cell)] >= 0) {
      return absl::InvalidArgumentError(what + " is given twice");
    }
    g.stochastic[g.Index(sc.cell)] = static_cast<int32_t>(i);
    if (sc.pushes.empty()) {
      return absl::InvalidArgumentError(what + " has no direction to push to");
    }
    double sum = 0;
    for (size_t k = 0; k < sc.pushes.size(); ++k) {
      const double p = sc.pushes[k].probability;
      if (!(p > 0 && p <= 1)) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": probability ", p, " of ",
                         DirectionName(sc.pushes[k].direction), " is not in (0, 1]"));
      }
      for (size_t j = 0; j < k; ++j) {
        if (sc.pushes[j].direction == sc.pushes[k].direction) {
          return absl::InvalidArgumentError(
              absl::StrCat(what, ": direction ", DirectionName(sc.pushes[k].direction),
                           " is given twice"));
        }
      }
      sum += p;
    }
    if (sum > 1 + kProbabilityTolerance) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": the push probabilities sum to ", sum, " > 1"));
    }
  }
  for (size_t r = 0; r < spec.regions.size(); ++r) {
    const Region& region = spec.regions[r];
    const std::string what = absl::StrCat("region ", region.name);
    if (!IsIdentifier(region.name)) {
      return absl::InvalidArgumentError(
          absl::StrCat("region name `", region.name,
                       "` is not a proposition (letters, digits and _)"));
    }
    for (size_t q = 0; q < r; ++q) {
      if (spec.regions[q].name == region.name) {
        return absl::InvalidArgumentError(what + " is given twice");
      }
    }
    for (Cell c : region.cells) {
      if (absl::Status s = check(c, what); !s.ok()) return s;
      g.label[g.Index(c)] |= Label{1} << r;
    }
  }
  absl::flat_hash_set<std::pair<size_t, int32_t>> starts;
  for (size_t i = 0; i < spec.starts.size(); ++i) {
    const GridStart& start = spec.starts[i];
    if (absl::Status s = check(start.cell, "start"); !s.ok()) return s;
    const int32_t battery = start.battery < 0 ? spec.battery_capacity : start.battery;
    if (!starts.insert({g.Index(start.cell), battery}).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("start ", CellName(start.cell), " is given twice"));
    }
    if (start.battery > spec.battery_capacity) {
      return absl::InvalidArgumentError(
          spec.battery_capacity < 0
              ? absl::StrCat("start ", CellName(start.cell),
                             ": a battery level is given but the grid has no battery")
              : absl::StrCat("start ", CellName(start.cell), ": battery ", start.battery,
                             " exceeds the capacity ", spec.battery_capacity));
    }
  }
  int32_t next = 0;
  for (int32_t y = 0; y < spec.height; ++y) {
    for (int32_t x = 0; x < spec.width; ++x) {
      int32_t& rank = g.rank[g.Index(Cell{x, y})];
      if (rank < 0) continue;
      rank = next++;
      g.free_cells.push_back(Cell{x, y});
    }
  }
  if (g.free_cells.empty())
    return absl::InvalidArgumentError("every cell is an obstacle");
  return g;
}

}  // namespace

absl::string_view DirectionName(Direction d) {
  static constexpr std::array<absl::string_view, 4> kNames = {"north", "east", "south",
                                                              "west"};
  return kNames[static_cast<size_t>(d)];
}

absl::StatusOr<GridworldSpec> ParseGridworld(absl::string_view text,
                                             absl::string_view name) {
  return Parser(name).Parse(text);
}

std::string GridworldToText(const GridworldSpec& spec) {
  std::string out = absl::StrCat("size ", spec.width, " ", spec.height, "\n");
  if (spec.battery_capacity >= 0) {
    absl::StrAppend(&out, "battery ", spec.battery_capacity, "\ncost ", spec.move_cost,
                    "\n");
  }
  for (Cell c : spec.obstacles) absl::StrAppend(&out, "obstacle ", CellName(c), "\n");
  for (const StochasticCell& sc : spec.stochastic) {
    absl::StrAppend(&out, "stochastic ", CellName(sc.cell));
    double stay = 1;
    for (const Push& p : sc.pushes) stay -= p.probability;
    absl::StrAppend(&out, " stay ", absl::StrFormat("%.17g", std::max(0.0, stay)));
    for (const Push& p : sc.pushes) {
      absl::StrAppend(&out, " ", DirectionName(p.direction), " ",
                      absl::StrFormat("%.17g", p.probability));
    }
    out += '\n';
  }
  for (const Region& r : spec.regions) {
    absl::StrAppend(&out, "region ", r.name);
    for (Cell c : r.cells) absl::StrAppend(&out, " ", CellName(c));
    out += '\n';
  }
  for (const GridStart& s : spec.starts) {
    absl::StrAppend(&out, "start ", CellName(s.cell));
    if (s.battery >= 0) absl::StrAppend(&out, " battery ", s.battery);
    out += '\n';
  }
  return out;
}

absl::StatusOr<Mdp> BuildGridworld(const GridworldSpec& spec,
                                   std::function<bool()> should_stop, size_t max_bytes) {
  absl::StatusOr<Grid> grid = Validate(spec, max_bytes);
  if (!grid.ok()) return grid.status();
  const Grid& g = *grid;
  const bool has_battery = spec.battery_capacity >= 0;
  const int32_t levels = has_battery ? spec.battery_capacity + 1 : 1;
  auto state_of = [&](Cell c, int32_t level) {
    return static_cast<StateIndex>(int64_t{g.rank[g.Index(c)]} * levels + level);
  };
  std::vector<std::string> props;
  for (const Region& r : spec.regions) props.push_back(r.name);
  MdpBuilder::Options options;
  options.should_stop = std::move(should_stop);
  options.max_bytes = max_bytes;
  MdpBuilder builder(std::move(props), options);
  std::vector<std::string> variables = {"x", "y"};
  if (has_battery) variables.emplace_back("battery");
  const size_t num_variables = variables.size();
  builder.SetVariables(std::move(variables));
  const size_t num_states = g.free_cells.size() * size_t(levels);
  if (absl::Status s =
          builder.Reserve(num_states, 4 * num_states,
                          4 * num_states + 16 * spec.stochastic.size() * size_t(levels),
                          num_variables, "the gridworld");
      !s.ok()) {
    return s;
  }

  std::array<std::pair<StateIndex, double>, 5> outcomes{};
  for (Cell c : g.free_cells) {
    if (builder.stopped()) break;  // Build reports it
    const Label label = g.label[g.Index(c)];
    for (int32_t level = 0; level < levels; ++level) {
      const StateIndex self = state_of(c, level);
      builder.AddState(label);
      const std::array<int32_t, 3> value = {c.x, c.y, level};
      builder.SetValuation(self, absl::MakeConstSpan(value.data(), has_battery ? 3 : 2));
      if (has_battery && level < spec.move_cost) {
        builder.AddChoice("idle");
        builder.AddTransition(self, 1);
        continue;
      }
      const int32_t after = has_battery ? level - spec.move_cost : 0;
      for (Direction d : kDirections) {
        builder.AddChoice(std::string(DirectionName(d)));
        const Cell entered = Step(c, d);
        if (!g.Free(entered)) {  // bounce back
          builder.AddTransition(state_of(c, after), 1);
          continue;
        }
        const int32_t stochastic = g.stochastic[g.Index(entered)];
        if (stochastic < 0) {
          builder.AddTransition(state_of(entered, after), 1);
          continue;
        }
        // Stay first, then the pushes that move; blocked pushes add to stay.
        size_t n = 1;
        double stay = 1;
        for (const Push& push : spec.stochastic[size_t(stochastic)].pushes) {
          const Cell pushed = Step(entered, push.direction);
          if (!g.Free(pushed)) continue;
          outcomes[n++] = {state_of(pushed, after), push.probability};
          stay -= push.probability;
        }
        outcomes[0] = {state_of(entered, after), stay};
        for (size_t k = stay > 1e-12 ? 0 : 1; k < n; ++k) {
          builder.AddTransition(outcomes[k].first, outcomes[k].second);
        }
      }
    }
  }
  if (spec.starts.empty()) {
    for (Cell c : g.free_cells) builder.AddInitialState(state_of(c, levels - 1));
  }
  for (const GridStart& start : spec.starts) {
    builder.AddInitialState(
        state_of(start.cell, start.battery < 0 ? levels - 1 : start.battery));
  }
  return std::move(builder).Build();
}

}  // namespace opportune::mdp
