#include "server/session_state.h"

namespace opportune::server {

absl::StatusOr<RobotClaim> RobotClaim::Take(RobotState& robot, const StopFn& stop) {
  absl::MutexLock lock(&robot.mu);
  const absl::Condition free(
      +[](bool* claimed) { return !*claimed; }, &robot.claimed);
  // Polled: a stop function is no condition the mutex can wait for.
  while (!robot.mu.AwaitWithTimeout(free, absl::Milliseconds(20))) {
    if (stop == nullptr) continue;
    if (absl::Status s = stop(); !s.ok()) return s;
  }
  robot.claimed = true;
  return RobotClaim(&robot);
}

RobotClaim::~RobotClaim() {
  if (robot_ == nullptr) return;
  absl::MutexLock lock(&robot_->mu);
  robot_->claimed = false;
}

v1::Session Describe(const SessionState& session) {
  absl::MutexLock lock(&session.mu);
  v1::Session out = session.summary;
  out.set_id(session.id);
  out.set_tenant(session.tenant);
  out.set_display_name(session.request.display_name());
  *out.mutable_options() = session.request.options();
  out.set_created_unix_ms(session.created_unix_ms);
  out.set_solved(session.plan != nullptr);
  out.set_robots(static_cast<int32_t>(session.robots.size()));
  return out;
}

planning::Mode ModeOf(const SessionState& session, int requested) {
  const int mode =
      requested != v1::MODE_UNSPECIFIED ? requested : session.request.options().mode();
  switch (mode) {
    case v1::MODE_ALLOW_POSITIVE:
      return planning::Mode::kAllowPositive;
    case v1::MODE_MAX_PROBABILITY:
      return planning::Mode::kMaxProbability;
    default:
      return planning::Mode::kAlmostSureOnly;
  }
}

}  // namespace opportune::server
