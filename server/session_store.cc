#include "server/session_store.h"

#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace opportune::server {

absl::StatusOr<std::vector<std::string>> SessionStore::LoadRobotIdsOf(
    absl::string_view session_id) {
  absl::StatusOr<std::vector<StoredRobot>> robots = LoadRobotsOf(session_id);
  if (!robots.ok()) return robots.status();
  std::vector<std::string> ids;
  ids.reserve(robots->size());
  for (StoredRobot& r : *robots) ids.push_back(std::move(r.robot_id));
  return ids;
}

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
