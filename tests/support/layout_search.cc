// Searches for a 5 x 5 gridworld on which every claim of the paper's running example
// holds (paper notes, section 7): random layouts improved by local changes (hill
// climbing on the number of claims that hold), each scored by the solver itself.
// Not a test; it found examples/cleaning-robot.grid:
//   build/tests/layout_search [seed] [max_steps]
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>

#include "core/mdp/gridworld.h"
#include "tests/support/running_example.h"

namespace opportune::testing {
namespace {

using mdp::Cell;
using mdp::Direction;
using mdp::GridworldSpec;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Layout {
  std::vector<Cell> obstacles;
  std::vector<mdp::StochasticCell> stochastic;
  std::vector<Cell> regions;  // a, b, c, d, e, f
};

GridworldSpec ToSpec(const Layout& l) {
  GridworldSpec spec;
  spec.width = spec.height = 5;
  spec.battery_capacity = 4;
  spec.obstacles = l.obstacles;
  spec.stochastic = l.stochastic;
  const char* names[] = {"a", "b", "c", "d", "e", "f"};
  for (int i = 0; i < 6; ++i) spec.regions.push_back({names[i], {l.regions[size_t(i)]}});
  return spec;
}

class Search {
 public:
  explicit Search(uint32_t seed) : rng_(seed) {}

  int Pick(int lo, int hi) { return std::uniform_int_distribution(lo, hi)(rng_); }
  Cell RandomCell() { return Cell{Pick(0, 4), Pick(0, 4)}; }

  bool Used(const Layout& l, Cell c) const {
    for (Cell o : l.obstacles) {
      if (o == c) return true;
    }
    for (Cell r : l.regions) {
      if (r == c) return true;
    }
    return false;
  }
  static bool Protected(Cell c) {
    return (c.x == 2 && c.y >= 1 && c.y <= 4) || (c.x == 1 && c.y <= 2);
  }
  mdp::StochasticCell RandomArrows(Cell c) {
    mdp::StochasticCell sc{c, {}};
    for (Direction d : mdp::kDirections) {
      if (Pick(0, 2) == 0) sc.pushes.push_back({d, 0});
    }
    if (sc.pushes.empty()) sc.pushes.push_back({mdp::kDirections[size_t(Pick(0, 3))], 0});
    for (auto& p : sc.pushes) p.probability = 1.0 / double(sc.pushes.size() + 1);
    return sc;
  }
  Layout Random() {
    Layout l;
    for (int i = 0; i < 6; ++i) {
      Cell c;
      do {
        c = RandomCell();
      } while (Used(l, c) || (c.x == 2 && c.y >= 1 && c.y <= 3));
      l.regions.push_back(c);
    }
    for (int i = Pick(0, 3); i > 0; --i) {
      const Cell c = RandomCell();
      if (!Used(l, c) && !Protected(c)) l.obstacles.push_back(c);
    }
    auto arrows = [](Cell c, std::vector<Direction> ds) {
      mdp::StochasticCell sc{c, {}};
      for (Direction d : ds) sc.pushes.push_back({d, 1.0 / double(ds.size() + 1)});
      return sc;
    };
    l.stochastic.push_back(arrows({1, 1}, {Direction::kNorth, Direction::kSouth}));
    l.stochastic.push_back(arrows({2, 2}, {Direction::kWest, Direction::kNorth}));
    for (int i = Pick(0, 5); i > 0; --i) {
      const Cell c = RandomCell();
      bool taken = false;
      for (const auto& s : l.stochastic) taken = taken || s.cell == c;
      for (Cell o : l.obstacles) taken = taken || o == c;
      if (!taken) l.stochastic.push_back(RandomArrows(c));
    }
    return l;
  }
  Layout Mutate(Layout l) {
    switch (Pick(0, 3)) {
      case 0: {  // move a region
        const size_t i = size_t(Pick(0, 5));
        Cell c = RandomCell();
        if (!Used(l, c) && !(c.x == 2 && c.y >= 1 && c.y <= 3)) l.regions[i] = c;
        break;
      }
      case 1: {  // toggle an obstacle
        const Cell c = RandomCell();
        auto it = std::find(l.obstacles.begin(), l.obstacles.end(), c);
        bool stochastic = false;
        for (const auto& s : l.stochastic) stochastic = stochastic || s.cell == c;
        if (it != l.obstacles.end()) {
          l.obstacles.erase(it);
        } else if (!Used(l, c) && !Protected(c) && !stochastic) {
          l.obstacles.push_back(c);
        }
        break;
      }
      default: {  // change, add or remove a stochastic cell (not the two fixed ones)
        const Cell c = RandomCell();
        if ((c.x == 1 && c.y == 1) || (c.x == 2 && c.y == 2)) break;
        if (std::find(l.obstacles.begin(), l.obstacles.end(), c) != l.obstacles.end())
          break;
        auto it = std::find_if(l.stochastic.begin(), l.stochastic.end(),
                               [&](const auto& s) { return s.cell == c; });
        if (it != l.stochastic.end() && Pick(0, 1) == 0) {
          l.stochastic.erase(it);
        } else if (it != l.stochastic.end()) {
          *it = RandomArrows(c);
        } else {
          l.stochastic.push_back(RandomArrows(c));
        }
      }
    }
    return l;
  }

  // Claims that hold, or -1 when the layout is invalid.
  using Automaton = std::shared_ptr<const opportune::preferences::PreferenceAutomaton>;
  int Score(const Layout& l, const Automaton& po1, const Automaton& po2,
            std::vector<Claim>* out = nullptr) {
    absl::StatusOr<mdp::Mdp> m = mdp::BuildGridworld(ToSpec(l));
    if (!m.ok()) return -1;
    auto model = std::make_shared<const mdp::Mdp>(*std::move(m));
    auto p1 = SolveFromEverywhere(model, po1);
    auto p2 = SolveFromEverywhere(model, po2);
    if (!p1.ok() || !p2.ok()) return -1;
    std::vector<Claim> claims = RunningExampleClaims(**p1, **p2);
    int score = 0;
    for (const Claim& c : claims) score += c.holds ? 1 : 0;
    if (out != nullptr) *out = claims;
    return score;
  }

 private:
  std::mt19937 rng_;
};

}  // namespace
}  // namespace opportune::testing

int main(int argc, char** argv) {
  using namespace opportune::testing;
  const uint32_t seed = argc > 1 ? uint32_t(std::atoi(argv[1])) : 1;
  const int max_steps = argc > 2 ? std::atoi(argv[2]) : 200000;
  const std::string dir = OPPORTUNE_SOURCE_DIR "/examples/";
  const auto po1 = *AutomatonOf(ReadFile(dir + "po1.pref"));
  const auto po2 = *AutomatonOf(ReadFile(dir + "po2.pref"));
  Search search(seed);
  Layout best = search.Random();
  int best_score = search.Score(best, po1, po2);
  for (int step = 0; step < max_steps; ++step) {
    Layout next = step % 2000 == 1999 ? search.Random() : search.Mutate(best);
    const int score = search.Score(next, po1, po2);
    if (score >= best_score || (step % 2000 == 1999 && score > best_score - 3)) {
      if (score > best_score) std::fprintf(stderr, "step %d: %d claims\n", step, score);
      best = next;
      best_score = score;
    }
    if (best_score == 19) {
      // Simplify: drop every stochastic cell, arrow and obstacle the claims do not need.
      for (bool changed = true; changed;) {
        changed = false;
        for (size_t i = 0; i < best.stochastic.size() && !changed; ++i) {
          Layout fewer = best;
          fewer.stochastic.erase(fewer.stochastic.begin() + long(i));
          if (search.Score(fewer, po1, po2) == 19) {
            best = fewer;
            changed = true;
          }
          for (size_t k = 0; k < best.stochastic[i].pushes.size() && !changed &&
                             best.stochastic[i].pushes.size() > 1;
               ++k) {
            Layout less = best;
            auto& pushes = less.stochastic[i].pushes;
            pushes.erase(pushes.begin() + long(k));
            for (auto& p : pushes) p.probability = 1.0 / double(pushes.size() + 1);
            if (search.Score(less, po1, po2) == 19) {
              best = less;
              changed = true;
            }
          }
        }
        for (size_t i = 0; i < best.obstacles.size() && !changed; ++i) {
          Layout fewer = best;
          fewer.obstacles.erase(fewer.obstacles.begin() + long(i));
          if (search.Score(fewer, po1, po2) == 19) {
            best = fewer;
            changed = true;
          }
        }
      }
      std::printf("%s", opportune::mdp::GridworldToText(ToSpec(best)).c_str());
      return 0;
    }
  }
  std::vector<Claim> claims;
  search.Score(best, po1, po2, &claims);
  for (const Claim& c : claims)
    std::fprintf(stderr, "%s %s\n", c.holds ? "ok  " : "FAIL", c.what.c_str());
  std::printf("%s", opportune::mdp::GridworldToText(ToSpec(best)).c_str());
  return 1;
}
