// Bearer tokens mapped to tenants, read from a token file: one `TOKEN TENANT` pair per
// line, `#` comments, blank lines ignored. Without a token file every caller is the
// tenant "default" (a single-user server on loopback).
#ifndef OPPORTUNE_SERVER_TENANTS_H_
#define OPPORTUNE_SERVER_TENANTS_H_

#include <string>

#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

class Tenants {
 public:
  Tenants() = default;  // no authentication
  // Errors name the file and line of a malformed entry or a token given twice.
  static absl::StatusOr<Tenants> Parse(absl::string_view text, absl::string_view name);
  static absl::StatusOr<Tenants> Load(const std::string& path);

  bool enabled() const { return !tenant_of_token_.empty(); }
  // The tenant of an `authorization` metadata value ("Bearer TOKEN"); UNAUTHENTICATED
  // when it is missing, malformed or unknown.
  absl::StatusOr<std::string> Authenticate(absl::string_view authorization) const;

 private:
  absl::flat_hash_map<std::string, std::string> tenant_of_token_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_TENANTS_H_
