// JSON models under a 64 MiB budget.
#include <cstdint>
#include <string>

#include "core/mdp/json_format.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<opportune::mdp::Mdp> m =
      opportune::mdp::ParseMdpJson(text, "fuzz.json", opportune::fuzz::StopAfter(2),
                                   opportune::fuzz::kModelBudgetBytes);
  if (!m.ok()) {
    if (m.status().code() != absl::StatusCode::kCancelled) {
      opportune::fuzz::CheckError(m.status());
    }
    return 0;
  }
  // What was accepted converts back and reads again to the same model.
  const std::string again = opportune::mdp::MdpToJson(*m);
  absl::StatusOr<opportune::mdp::Mdp> reread = opportune::mdp::ParseMdpJson(again);
  opportune::fuzz::Require(reread.ok(), "an accepted model that does not read back",
                           reread.status().message());
  opportune::fuzz::Require(opportune::mdp::MdpToJson(*reread) == again,
                           "a model that changes when read back");
  return 0;
}
