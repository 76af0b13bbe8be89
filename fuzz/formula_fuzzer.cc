// scLTL formulas: parse, translate and minimize with small limits, then check the DFA
// is well formed (complete on a sample of letters) and its exports are produced.
#include <cstdint>
#include <string>

#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  opportune::automata::TranslateOptions options;
  options.max_states = 1 << 12;
  options.max_bdd_nodes = 1 << 18;
  options.max_cubes = 1 << 16;
  options.should_stop = opportune::fuzz::StopAfter(2);
  absl::StatusOr<opportune::automata::Dfa> dfa =
      opportune::automata::TranslateScLtl(text, options);
  if (!dfa.ok()) {
    if (dfa.status().code() != absl::StatusCode::kCancelled) {
      opportune::fuzz::CheckError(dfa.status());
    }
    return 0;
  }
  opportune::fuzz::Require(dfa->num_states() >= 1, "a DFA without states");
  const auto n = static_cast<opportune::automata::StateId>(dfa->num_states());
  for (uint64_t letter = 0; letter < 64; ++letter) {
    for (opportune::automata::StateId q = 0; q < n; ++q) {
      opportune::fuzz::Require(dfa->Successor(q, letter * 0x9E3779B97F4A7C15ULL) < n,
                               "a successor out of range");
    }
  }
  if (dfa->num_states() <= 256) {
    opportune::automata::ToJson(*dfa);
    opportune::automata::ToHoa(*dfa);
  }
  return 0;
}
