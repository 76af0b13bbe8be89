#include "server/tenants.h"

#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/util/text_file.h"

namespace opportune::server {

absl::StatusOr<Tenants> Tenants::Parse(absl::string_view text, absl::string_view name) {
  Tenants t;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line.substr(0, line.find('#')));
    if (line.empty()) continue;
    std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (fields.size() != 2) {
      return absl::InvalidArgumentError(absl::StrCat(name, ":", line_number,
                                                     ": expected `TOKEN TENANT`, got ",
                                                     fields.size(), " fields"));
    }
    if (!t.tenant_of_token_.emplace(fields[0], fields[1]).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ":", line_number, ": this token is listed twice"));
    }
  }
  return t;
}

absl::StatusOr<Tenants> Tenants::Load(const std::string& path) {
  std::string text;
  if (absl::Status s = ReadTextFile(path, text); !s.ok()) return s;
  absl::StatusOr<Tenants> t = Parse(text, path);
  if (t.ok() && !t->enabled()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": no tokens"));
  }
  return t;
}

absl::StatusOr<std::string> Tenants::Authenticate(absl::string_view authorization) const {
  if (!enabled()) return std::string("default");
  if (authorization.empty()) {
    return absl::UnauthenticatedError("missing `authorization: Bearer TOKEN` metadata");
  }
  constexpr absl::string_view kBearer = "Bearer ";
  if (!absl::StartsWithIgnoreCase(authorization, kBearer)) {
    return absl::UnauthenticatedError(
        "the `authorization` metadata must be `Bearer TOKEN`");
  }
  auto it = tenant_of_token_.find(authorization.substr(kBearer.size()));
  if (it == tenant_of_token_.end()) {
    return absl::UnauthenticatedError("unknown bearer token");
  }
  return it->second;
}

}  // namespace opportune::server
