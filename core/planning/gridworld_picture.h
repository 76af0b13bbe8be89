// A picture of a gridworld as SVG: the grid with North up, obstacles in black,
// stochastic cells with green arrows for their pushes, regions as coloured letters,
// start cells ringed, and, given a plan, the action the executor takes in each cell
// for a fresh start with a given battery level (blue arrow, the rule's initial: S for
// SASI, P for SPI, A for the almost-sure fallback, - for no winning action).
//
// Each drawn decision is a <g class="decision" data-cell="x,y" data-action="west"
// data-rule="SASI"> element, so tools (and the tests) can read the picture back.
#ifndef OPPORTUNE_CORE_PLANNING_GRIDWORLD_PICTURE_H_
#define OPPORTUNE_CORE_PLANNING_GRIDWORLD_PICTURE_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/mdp/gridworld.h"
#include "core/planning/executor.h"
#include "core/planning/plan.h"

namespace opportune::planning {

struct PictureOptions {
  std::string title;
  // With a plan (solved on BuildGridworld(spec) from every cell at this battery
  // level), the decisions are drawn.
  std::shared_ptr<const Plan> plan;
  int battery = 0;
  Mode mode = Mode::kAlmostSureOnly;
};

absl::StatusOr<std::string> GridworldSvg(const mdp::GridworldSpec& spec,
                                         const PictureOptions& options);

}  // namespace opportune::planning

#endif  // OPPORTUNE_CORE_PLANNING_GRIDWORLD_PICTURE_H_
