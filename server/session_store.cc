#include "server/session_store.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace opportune::server {

absl::StatusOr<std::unique_ptr<SessionStore>> OpenSessionStore(absl::string_view url) {
  if (url == "memory") return NewMemorySessionStore();
  if (absl::StartsWith(url, "redis://")) return OpenRedisSessionStore(url);
  if (absl::StartsWith(url, "sqlite:") && url.size() > 7) {
    return OpenSqliteSessionStore(std::string(url.substr(7)));
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "store `", url, "`: expected sqlite:PATH, redis://HOST:PORT or memory"));
}

}  // namespace opportune::server
