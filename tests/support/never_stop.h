// The stop function of a call that is never cancelled and has no deadline.
#ifndef OPPORTUNE_TESTS_SUPPORT_NEVER_STOP_H_
#define OPPORTUNE_TESTS_SUPPORT_NEVER_STOP_H_

#include "absl/status/status.h"

namespace opportune::testing {

inline absl::Status NeverStop() { return absl::OkStatus(); }

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SUPPORT_NEVER_STOP_H_
