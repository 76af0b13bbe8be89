// Preference specifications in both formats (the first line decides): parse, build the
// order, and for small ones the preference automaton with small translation limits.
#include <cstdint>
#include <string>

#include "core/preferences/preference_automaton.h"
#include "core/preferences/preference_order.h"
#include "core/preferences/specification.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace pref = opportune::preferences;
  const std::string text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<pref::Specification> spec = pref::ParseSpecification(text, "fuzz.pref");
  if (!spec.ok()) {
    opportune::fuzz::CheckError(spec.status());
    return 0;
  }
  absl::StatusOr<pref::PreferenceOrder> order = pref::BuildPreferenceOrder(*spec);
  if (!order.ok()) {
    opportune::fuzz::CheckError(order.status());
    return 0;
  }
  if (order->size() > 8) return 0;  // the automaton of many outcomes is slow, not wrong
  opportune::automata::TranslateOptions options;
  options.max_states = 1 << 10;
  options.max_bdd_nodes = 1 << 16;
  options.should_stop = opportune::fuzz::StopAfter(2);
  absl::StatusOr<std::shared_ptr<const pref::PreferenceAutomaton>> automaton =
      pref::PreferenceAutomaton::Build(
          std::make_shared<const pref::PreferenceOrder>(*std::move(order)), options);
  if (!automaton.ok() && automaton.status().code() != absl::StatusCode::kCancelled) {
    opportune::fuzz::CheckError(automaton.status());
  }
  return 0;
}
