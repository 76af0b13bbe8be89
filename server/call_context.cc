#include "server/call_context.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "proto/status_details.h"

namespace opportune::server {

StopFn LimitedStop(StopFn stop, double seconds) {
  if (seconds <= 0) return stop;
  const absl::Time end = absl::Now() + absl::Seconds(seconds);
  return [stop = std::move(stop), end, seconds]() -> absl::Status {
    if (absl::Now() > end) {
      return rpc::WithReason(absl::DeadlineExceededError(absl::StrCat(
                                 "the work took longer than this server's limit of ",
                                 seconds, " s (--max-solve-seconds)")),
                             "SOLVE_TOO_LONG");
    }
    return stop != nullptr ? stop() : absl::OkStatus();
  };
}

}  // namespace opportune::server
