#include "server/session_state.h"

namespace opportune::server {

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
