// State strings ("x=2,y=1,battery=4", "2,1,4", "17") on a model with variables and on
// one without; an accepted name names a state that prints back to the same state.
#include <cstdint>
#include <string>

#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "fuzz/fuzz_checks.h"

namespace {

const opportune::mdp::Mdp& WithVariables() {
  static const auto* m = new opportune::mdp::Mdp(
      opportune::mdp::BuildGridworld(
          opportune::mdp::ParseGridworld("size 4 3\nbattery 5\nobstacle 1,1\n").value())
          .value());
  return *m;
}

const opportune::mdp::Mdp& WithoutVariables() {
  static const auto* m =
      new opportune::mdp::Mdp(opportune::mdp::ParseMdpJson(
                                  R"({"propositions": [], "initial": [0], "states": [
               {"choices": [{"action": "a", "transitions": [[1, 1]]}]},
               {"choices": [{"action": "a", "transitions": [[0, 1]]}]}]})")
                                  .value());
  return *m;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (const opportune::mdp::Mdp* m : {&WithVariables(), &WithoutVariables()}) {
    absl::StatusOr<opportune::mdp::StateIndex> s = opportune::mdp::ParseState(*m, text);
    if (!s.ok()) {
      opportune::fuzz::CheckError(s.status());
      continue;
    }
    opportune::fuzz::Require(*s < m->num_states(), "a state out of range");
    absl::StatusOr<opportune::mdp::StateIndex> again =
        opportune::mdp::ParseState(*m, m->StateName(*s));
    opportune::fuzz::Require(again.ok() && *again == *s,
                             "a state whose name does not read back");
  }
  return 0;
}
