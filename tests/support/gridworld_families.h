// The generated gridworld families of the benchmarks and the tests (seeded): slippery N x
// N worlds (every free cell pushes along one arrow) and worlds with a battery.
#ifndef OPPORTUNE_TESTS_SUPPORT_GRIDWORLD_FAMILIES_H_
#define OPPORTUNE_TESTS_SUPPORT_GRIDWORLD_FAMILIES_H_

#include <algorithm>
#include <array>
#include <random>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"

namespace opportune::testing {

using mdp::Cell;
using mdp::GridworldSpec;

// Regions a, b, c, ... (`count` of them): square blocks at seeded positions.
inline void AddRegions(GridworldSpec& spec, int32_t block, int count, std::mt19937& rng) {
  std::uniform_int_distribution<int32_t> pos(0, spec.width - block);
  for (int i = 0; i < count; ++i) {
    mdp::Region r{std::string(1, char('a' + i)), {}};
    const int32_t x0 = pos(rng);
    const int32_t y0 = pos(rng);
    for (int32_t y = y0; y < y0 + block; ++y) {
      for (int32_t x = x0; x < x0 + block; ++x) r.cells.push_back(Cell{x, y});
    }
    spec.regions.push_back(std::move(r));
  }
}

// A seeded fraction of the cells outside every region and the start, row by row.
inline std::vector<Cell> SeededFreeCells(const GridworldSpec& spec, double fraction,
                                         std::mt19937& rng) {
  std::vector<bool> taken(size_t(spec.width) * spec.height);
  for (const mdp::Region& r : spec.regions) {
    for (Cell c : r.cells) taken[size_t(c.y) * spec.width + c.x] = true;
  }
  for (const mdp::GridStart& s : spec.starts) {
    taken[size_t(s.cell.y) * spec.width + s.cell.x] = true;
  }
  std::vector<Cell> cells;
  std::bernoulli_distribution chosen(fraction);
  for (int32_t y = 0; y < spec.height; ++y) {
    for (int32_t x = 0; x < spec.width; ++x) {
      if (!taken[size_t(y) * spec.width + x] && chosen(rng)) cells.push_back(Cell{x, y});
    }
  }
  return cells;
}

// Obstacles on a seeded fraction of the cells outside every region and the start.
inline void AddObstacles(GridworldSpec& spec, double fraction, std::mt19937& rng) {
  for (Cell c : SeededFreeCells(spec, fraction, rng)) spec.obstacles.push_back(c);
}

inline bool IsObstacle(const std::vector<bool>& blocked, const GridworldSpec& spec,
                       Cell c) {
  return blocked[size_t(c.y) * spec.width + c.x];
}

// Stochastic cells on a fraction of the free cells, pushing along `arrows` random
// directions with probability `push` each.
inline void AddStochastic(GridworldSpec& spec, double fraction, int arrows, double push,
                          std::mt19937& rng) {
  std::vector<bool> blocked(size_t(spec.width) * spec.height);
  for (Cell c : spec.obstacles) blocked[size_t(c.y) * spec.width + c.x] = true;
  std::bernoulli_distribution stochastic(fraction);
  for (int32_t y = 0; y < spec.height; ++y) {
    for (int32_t x = 0; x < spec.width; ++x) {
      if (IsObstacle(blocked, spec, Cell{x, y}) || !stochastic(rng)) continue;
      std::array<mdp::Direction, 4> dirs = mdp::kDirections;
      std::shuffle(dirs.begin(), dirs.end(), rng);
      mdp::StochasticCell sc{Cell{x, y}, {}};
      for (int k = 0; k < arrows; ++k) sc.pushes.push_back(mdp::Push{dirs[k], push});
      spec.stochastic.push_back(std::move(sc));
    }
  }
}

inline GridworldSpec Slippery(int32_t n) {
  std::mt19937 rng(1000 + n);
  GridworldSpec spec;
  spec.width = spec.height = n;
  spec.starts.push_back({Cell{n / 2, n / 2}, -1});
  AddRegions(spec, 8, 3, rng);
  AddObstacles(spec, 0.02, rng);
  AddStochastic(spec, 1.0, 1, 0.2, rng);
  return spec;
}

// Slippery worlds with hazards: regions a and b, and region c on a seeded 8% of the
// other cells. With "reach b before any c" preferred to "reach a", every step near a
// hazard is a gamble on the better outcome, and a failed gamble can be retried from
// where the push left the robot: p* lies strictly between 0 and 1 on strongly
// connected parts of the improvement MDP, which interval iteration must iterate.
inline GridworldSpec Gambles(int32_t n) {
  std::mt19937 rng(3000 + n);
  GridworldSpec spec;
  spec.width = spec.height = n;
  spec.starts.push_back({Cell{n / 2, n / 2}, -1});
  AddRegions(spec, 6, 2, rng);
  mdp::Region hazards{"c", SeededFreeCells(spec, 0.08, rng)};
  spec.regions.push_back(std::move(hazards));
  AddStochastic(spec, 1.0, 1, 0.2, rng);
  return spec;
}

// `regions` regions a, b, ...
inline GridworldSpec WithBattery(int32_t n, int32_t capacity, int regions = 3) {
  std::mt19937 rng(2000 + n);
  GridworldSpec spec;
  spec.width = spec.height = n;
  spec.battery_capacity = capacity;
  spec.starts.push_back({Cell{n / 2, n / 2}, -1});
  AddRegions(spec, 4, regions, rng);
  AddObstacles(spec, 0.05, rng);
  AddStochastic(spec, 0.3, 2, 0.25, rng);
  return spec;
}

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_GRIDWORLD_FAMILIES_H_
