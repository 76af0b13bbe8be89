// PRISM explicit files: the input holds the .tra, .lab and .sta texts separated by
// the byte 0x00 (a missing part is empty), read under a 64 MiB budget.
#include <cstdint>
#include <string>
#include <vector>

#include "absl/strings/str_split.h"
#include "core/mdp/prism_explicit.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> parts = absl::StrSplit(input, absl::MaxSplits('\0', 2));
  parts.resize(3);
  absl::StatusOr<opportune::mdp::Mdp> m = opportune::mdp::ParsePrismExplicit(
      parts[0], parts[1], parts[2], opportune::fuzz::StopAfter(2),
      opportune::fuzz::kModelBudgetBytes);
  if (!m.ok()) {
    if (m.status().code() != absl::StatusCode::kCancelled) {
      opportune::fuzz::CheckError(m.status());
    }
    return 0;
  }
  const opportune::mdp::PrismFiles files = opportune::mdp::MdpToPrismExplicit(*m);
  absl::StatusOr<opportune::mdp::Mdp> again =
      opportune::mdp::ParsePrismExplicit(files.tra, files.lab, files.sta);
  opportune::fuzz::Require(again.ok(), "an accepted model that does not read back",
                           again.status().message());
  return 0;
}
