// Gridworld configs under a 64 MiB budget; accepted ones round-trip through their text.
#include <cstdint>
#include <string>

#include "core/mdp/gridworld.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<opportune::mdp::GridworldSpec> spec =
      opportune::mdp::ParseGridworld(text, "fuzz.grid");
  if (!spec.ok()) {
    opportune::fuzz::CheckError(spec.status());
    return 0;
  }
  absl::StatusOr<opportune::mdp::Mdp> m = opportune::mdp::BuildGridworld(
      *spec, opportune::fuzz::StopAfter(2), opportune::fuzz::kModelBudgetBytes);
  if (!m.ok()) {
    if (m.status().code() != absl::StatusCode::kCancelled) {
      opportune::fuzz::CheckError(m.status());
    }
    return 0;
  }
  absl::StatusOr<opportune::mdp::GridworldSpec> again =
      opportune::mdp::ParseGridworld(opportune::mdp::GridworldToText(*spec));
  opportune::fuzz::Require(again.ok(), "an accepted grid whose text does not read back",
                           again.status().message());
  return 0;
}
