#include "server/store_errors.h"

#include <sqlite3.h>

#include <cerrno>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"

namespace opportune::server {

absl::Status StoreError(StoreFault fault, absl::string_view store, absl::string_view what,
                        absl::string_view words) {
  // The store's words are quoted up to a few hundred bytes: enough for any message a
  // store writes, and far below the service's message limit.
  const std::string message =
      absl::StrCat("session store (", store, "): ", what, ": ", BoundedText(words, 256));
  switch (fault) {
    case StoreFault::kUnavailable:
      return rpc::WithReason(absl::UnavailableError(message), "STORE_UNAVAILABLE");
    case StoreFault::kFull:
      return rpc::WithReason(absl::ResourceExhaustedError(message), "STORE_FULL");
    case StoreFault::kCorrupt:
      return rpc::WithReason(absl::DataLossError(message), "STORE_CORRUPT");
    case StoreFault::kOther:
      break;
  }
  return rpc::WithReason(absl::InternalError(message), "STORE_ERROR");
}

StoreFault RedisFault(absl::string_view error_reply) {
  const absl::string_view kind =
      *absl::StrSplit(error_reply, absl::MaxSplits(' ', 1)).begin();
  // Redis's own kinds of "not now": the data set is loading, a script is running, a
  // replica is read-only or has lost its master, a cluster is changing.
  for (absl::string_view later : {"LOADING", "BUSY", "READONLY", "MASTERDOWN", "TRYAGAIN",
                                  "CLUSTERDOWN", "NOREPLICAS", "MISCONF"}) {
    if (kind == later) return StoreFault::kUnavailable;
  }
  if (kind == "OOM") return StoreFault::kFull;
  return StoreFault::kOther;
}

StoreFault SqliteFault(int result_code, int system_errno) {
  if (system_errno == ENOSPC || system_errno == EDQUOT || system_errno == EFBIG) {
    return StoreFault::kFull;
  }
  switch (result_code & 0xff) {  // the primary code of an extended one
    case SQLITE_FULL:
    case SQLITE_NOMEM:
      return StoreFault::kFull;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_READONLY:
    case SQLITE_PROTOCOL:
      return StoreFault::kUnavailable;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return StoreFault::kCorrupt;
    default:
      return StoreFault::kOther;
  }
}

}  // namespace opportune::server
