#include "core/planning/solve_memory.h"

#include <cstdint>
#include <string>

#include "absl/numeric/int128.h"
#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace opportune::planning {
namespace {

uint64_t ProbabilityResults(const SolutionShape& s) {
  return (s.improvement_probability ? 1 : 0) + (s.node_probabilities ? s.nodes : 0);
}

std::string MiB(uint64_t bytes) {
  return absl::StrFormat("%.1f MiB", static_cast<double>(bytes) / (1 << 20));
}

// Counts fit 32 bits each in practice, but nodes times states need not fit 64 bits
// in principle: summed in 128 bits and saturated.
using Wide = absl::uint128;
uint64_t Saturated(Wide bytes) {
  return bytes > Wide(UINT64_MAX) ? UINT64_MAX : static_cast<uint64_t>(bytes);
}

Wide Held(const SolutionShape& s) {
  return Wide{s.product_transitions} * 4 + Wide{s.product_choices} * (9 + s.nodes / 8) +
         Wide{s.product_states} *
             (24 + Wide{5} * s.nodes + Wide{21} * ProbabilityResults(s)) +
         Wide{s.model_transitions} * 12 + Wide{s.model_states} * 24;
}

}  // namespace

uint64_t HeldBytes(const SolutionShape& s) { return Saturated(Held(s)); }

uint64_t PeakSolveBytes(const SolutionShape& s) {
  Wide bytes = Held(s) + Wide{s.product_transitions} * 4 + Wide{s.product_states} * 4;
  if (ProbabilityResults(s) > 0) {
    bytes += Wide{s.product_transitions} * 8 + Wide{s.product_states} * 16;
  }
  return Saturated(bytes);
}

absl::Status CheckSolveMemory(const SolutionShape& shape, uint64_t budget) {
  const uint64_t need = PeakSolveBytes(shape);
  if (budget == 0 || need <= budget) return absl::OkStatus();
  SolutionShape without = shape;
  without.node_probabilities = false;
  const uint64_t need_without = PeakSolveBytes(without);
  std::string why = absl::StrCat(
      "solving would take about ", MiB(need), " (", shape.product_states,
      " product states, ", shape.product_transitions, " transitions, ", shape.nodes,
      " preference nodes), more than the solve budget of ", MiB(budget));
  const bool fits_without = shape.node_probabilities && need_without <= budget;
  if (shape.node_probabilities) {
    absl::StrAppend(&why, "; the per-node probabilities take ", MiB(need - need_without),
                    fits_without ? " of it, and the solve fits without them"
                                 : " of it, and the solve does not fit without them");
  }
  absl::Status status = absl::ResourceExhaustedError(why);
  status.SetPayload(kSolveMemoryPayload,
                    absl::Cord(fits_without ? "node_probabilities" : ""));
  return status;
}

}  // namespace opportune::planning
