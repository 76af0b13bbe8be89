// The errors a session store answers with when the fault is the store's, not the
// request's: a code a client can act on (UNAVAILABLE and RESOURCE_EXHAUSTED are worth
// a retry later, DATA_LOSS and INTERNAL are not), a reason, and the store's own words
// as a bounded excerpt (a store's error text is not ours to trust: it may be long or
// not UTF-8).
#ifndef OPPORTUNE_SERVER_STORE_ERRORS_H_
#define OPPORTUNE_SERVER_STORE_ERRORS_H_

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

enum class StoreFault {
  kUnavailable,  // unreachable, loading, busy, read-only, replaced: UNAVAILABLE
  kFull,         // out of disk or memory: RESOURCE_EXHAUSTED
  kCorrupt,      // what it holds is unreadable: DATA_LOSS
  kOther,        // anything else: INTERNAL
};

// "session store (STORE): WHAT: WORDS" with the code and reason of `fault`
// (STORE_UNAVAILABLE, STORE_FULL, STORE_CORRUPT, STORE_ERROR).
absl::Status StoreError(StoreFault fault, absl::string_view store, absl::string_view what,
                        absl::string_view words);

// How a Redis error reply reads: its first word is the error's kind (LOADING, BUSY,
// OOM, READONLY, MASTERDOWN, ...).
StoreFault RedisFault(absl::string_view error_reply);
// How a SQLite result code reads (SQLITE_FULL, SQLITE_BUSY, SQLITE_IOERR, ...), with
// the operating system's errno of the failure (sqlite3_system_errno): an I/O error
// that is ENOSPC, EDQUOT or EFBIG (a file size limit) is a full store.
StoreFault SqliteFault(int result_code, int system_errno = 0);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_STORE_ERRORS_H_
