#include "core/mdp/model_files.h"

#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/mdp/prism_explicit.h"

namespace opportune::mdp {
namespace {

absl::StatusOr<std::string> ReadText(const std::string& path) {
  if (path == "-") {
    return std::string(std::istreambuf_iterator<char>(std::cin),
                       std::istreambuf_iterator<char>());
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open `", path, "`"));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

}  // namespace

absl::StatusOr<Mdp> LoadModelFiles(const ModelFiles& files) {
  const bool json = absl::EndsWith(files.model, ".json") || files.model == "-";
  const bool grid = absl::EndsWith(files.model, ".grid");
  if ((json || grid) && (!files.lab.empty() || !files.sta.empty())) {
    return absl::InvalidArgumentError(
        absl::StrCat("`", files.model,
                     "` is not a PRISM transition file; label and state files "
                     "belong to PRISM models only"));
  }
  if (json || grid) {
    absl::StatusOr<std::string> text = ReadText(files.model);
    if (!text.ok()) return text.status();
    if (json) return ParseMdpJson(*text, files.model);
    absl::StatusOr<GridworldSpec> spec = ParseGridworld(*text, files.model);
    if (!spec.ok()) return spec.status();
    absl::StatusOr<Mdp> m = BuildGridworld(*spec);
    if (!m.ok()) {
      return absl::InvalidArgumentError(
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
  return ReadPrismExplicit(files.model, files.lab, files.sta);
}

}  // namespace opportune::mdp
