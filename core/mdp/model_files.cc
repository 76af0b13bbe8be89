#include "core/mdp/model_files.h"

#include <algorithm>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/mdp/prism_explicit.h"
#include "core/util/text_file.h"

namespace opportune::mdp {

absl::StatusOr<Mdp> LoadModelFiles(const ModelFiles& files) {
  const size_t max_bytes = std::min<uint64_t>(files.memory_budget_mb, uint64_t{1} << 40)
                           << 20;
  const bool json = absl::EndsWith(files.model, ".json") || files.model == "-";
  const bool grid = absl::EndsWith(files.model, ".grid");
  if ((json || grid) && (!files.lab.empty() || !files.sta.empty())) {
    return absl::InvalidArgumentError(
        absl::StrCat("`", files.model,
                     "` is not a PRISM transition file; label and state files "
                     "belong to PRISM models only"));
  }
  if (json || grid) {
    std::string text;
    if (absl::Status s = ReadTextFile(files.model, text); !s.ok()) return s;
    if (json) return ParseMdpJson(text, files.model, nullptr, max_bytes);
    absl::StatusOr<GridworldSpec> spec = ParseGridworld(text, files.model);
    if (!spec.ok()) return spec.status();
    absl::StatusOr<Mdp> m = BuildGridworld(*spec, nullptr, max_bytes);
    if (!m.ok()) {
      return absl::Status(m.status().code(),
                          absl::StrCat(files.model, ": ", m.status().message()));
    }
    return m;
  }
  if (files.lab.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "`", files.model,
        "` is neither a .json model nor a .grid gridworld; a PRISM transition file "
        "needs its label file (--lab FILE)"));
  }
  return ReadPrismExplicit(files.model, files.lab, files.sta, max_bytes);
}

}  // namespace opportune::mdp
