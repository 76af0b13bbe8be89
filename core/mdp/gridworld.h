// Gridworlds with the semantics of the paper's running example (paper notes, section
// 7), from a small config file (docs/formats.md):
//
//   size 5 5                  # width (x, West to East) and height (y, South to North)
//   battery 4                 # capacity in units; `cost 1` per action (the default)
//   obstacle 1,1 3,0..2       # cells; a..b ranges expand
//   stochastic 2,2 N W        # on entry: stay, or be pushed North or West (uniform)
//   stochastic 0,3 stay 0.6 E 0.4
//   region A 0,0              # the proposition A holds in these cells
//   start 2,1                 # initial cells (full battery; `start 2,1 battery 2`)
//
// Dynamics of action d in {north, east, south, west} from cell c with battery b:
// - b < cost: the robot cannot move; the state's only action is `idle` (a self-loop).
// - otherwise the battery drops by `cost`, and the robot heads for c + d. If that is a
//   wall or an obstacle it bounces back to c (probability 1). If it is a plain cell it
//   stays there. If it is a stochastic cell it stays there or is pushed one cell
//   further along one of the cell's arrows, with the given probabilities; a push into
//   a wall or an obstacle leaves it in the entered cell. Pushes do not chain.
// The label of a state is the set of regions containing its cell.
#ifndef OPPORTUNE_CORE_MDP_GRIDWORLD_H_
#define OPPORTUNE_CORE_MDP_GRIDWORLD_H_

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mdp/mdp.h"

namespace opportune::mdp {

enum class Direction : uint8_t { kNorth, kEast, kSouth, kWest };
inline constexpr std::array<Direction, 4> kDirections = {
    Direction::kNorth, Direction::kEast, Direction::kSouth, Direction::kWest};
// "north", "east", "south", "west": the action names of a gridworld.
absl::string_view DirectionName(Direction d);

struct Cell {
  int32_t x = 0;
  int32_t y = 0;
  friend bool operator==(const Cell&, const Cell&) = default;
};

struct Push {
  Direction direction;
  double probability;
};

struct StochasticCell {
  Cell cell;
  std::vector<Push> pushes;  // at most one per direction; the rest of 1 is "stay"
};

struct Region {
  std::string name;
  std::vector<Cell> cells;
};

struct GridStart {
  Cell cell;
  int32_t battery = -1;  // -1: full
};

struct GridworldSpec {
  int32_t width = 0;
  int32_t height = 0;
  int32_t battery_capacity = -1;  // -1: no battery (states are cells)
  int32_t move_cost = 1;
  std::vector<Cell> obstacles;
  std::vector<StochasticCell> stochastic;
  std::vector<Region> regions;
  std::vector<GridStart> starts;  // empty: every free cell with a full battery
};

// Errors are "NAME:LINE: what" (INVALID_ARGUMENT).
absl::StatusOr<GridworldSpec> ParseGridworld(absl::string_view text,
                                             absl::string_view name = "grid");

// The config text of a spec (ParseGridworld reads it back to the same spec).
std::string GridworldToText(const GridworldSpec& spec);

// Builds the MDP. States are the free cells in row-major order (y, then x), each with
// battery levels 0..capacity (ascending) when there is a battery; the state variables
// are x, y and battery. Errors: cells outside the grid, obstacles that are also
// stochastic, regions or starts, probabilities outside (0, 1] or summing above 1,
// repeated directions, cells or region names, and models too large to index.
// `should_stop` is polled while building (CANCELLED once it answers true). A model
// whose memory (EstimateMdpBytes, plus the grid's own arrays) would exceed `max_bytes`
// is RESOURCE_EXHAUSTED before anything is allocated.
absl::StatusOr<Mdp> BuildGridworld(const GridworldSpec& spec,
                                   std::function<bool()> should_stop = nullptr,
                                   size_t max_bytes = kDefaultModelMemoryBytes);

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_GRIDWORLD_H_
