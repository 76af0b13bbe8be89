// The claims the paper makes about its running example (paper notes, section 7), as
// checks on the solver's answers for a gridworld, PO1 and PO2. Shared by the test that
// asserts them on examples/cleaning-robot.grid and by the search that found that
// layout (tests/support/layout_search.cc).
#ifndef OPPORTUNE_TESTS_SUPPORT_RUNNING_EXAMPLE_H_
#define OPPORTUNE_TESTS_SUPPORT_RUNNING_EXAMPLE_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"
#include "core/planning/plan.h"
#include "core/preferences/preference_automaton.h"

namespace opportune::testing {

struct Claim {
  std::string what;
  bool holds = false;
};

// The preference automaton of a specification's text.
absl::StatusOr<std::shared_ptr<const preferences::PreferenceAutomaton>> AutomatonOf(
    const std::string& spec_text);

// Solves on `model` from every state (with `options`' other fields).
absl::StatusOr<std::shared_ptr<const planning::Plan>> SolveFromEverywhere(
    std::shared_ptr<const mdp::Mdp> model,
    std::shared_ptr<const preferences::PreferenceAutomaton> automaton,
    planning::SolveOptions options = {});

// Every claim of the notes, section 7, evaluated on the two plans.
std::vector<Claim> RunningExampleClaims(const planning::Plan& po1,
                                        const planning::Plan& po2);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_RUNNING_EXAMPLE_H_
