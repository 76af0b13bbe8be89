// `opportune plan`, `simulate` and `draw`: the whole pipeline offline on files.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_PLAN_COMMANDS_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_PLAN_COMMANDS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "core/mdp/model_files.h"
#include "tools/opportune/subcommand.h"

namespace opportune::cli {

struct PlanArgs {
  mdp::ModelFiles files;
  std::string spec;
  std::vector<std::string> states;
  bool positive = false;
  // "qualitative" (SASI, else SPI with --positive) or "max-probability" (SASI, else the
  // SPI action of highest p*); plan: --probabilities prints p* and p*_W.
  std::string opportunism = "qualitative";
  bool probabilities = false;
  uint64_t solve_memory_mb = 12288;  // SolveOptions::max_solve_bytes, as the server's
  // simulate only
  int episodes = 1000;
  int steps = 100;
  uint64_t seed = 1;
  // draw only
  int battery = -1;  // -1: full
  std::string output;
};

// `opportune plan`, `simulate` and `draw`: the offline planner on a model file (they
// share their options and the solve).
Subcommand AddPlanCommand(CLI::App& app);
Subcommand AddSimulateCommand(CLI::App& app);
Subcommand AddDrawCommand(CLI::App& app);

int RunPlan(const PlanArgs& args);
int RunDraw(const PlanArgs& args);
int RunSimulate(const PlanArgs& args);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_PLAN_COMMANDS_H_
