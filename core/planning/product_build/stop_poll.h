// Polls a caller's stop request every 2^16 units of work: often enough to stop within
// milliseconds, rarely enough to cost nothing per unit.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STOP_POLL_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STOP_POLL_H_

#include <cstddef>
#include <functional>

namespace opportune::planning::product_build {

// Not thread-safe: one thread counts and polls.
class StopPoll {
 public:
  explicit StopPoll(const std::function<bool()>& should_stop)
      : should_stop_(should_stop) {}
  // Counts one unit of work; whether the caller asked to stop (checked every 2^16).
  bool StopRequested() {
    return (++count_ & 0xFFFF) == 0 && should_stop_ && should_stop_();
  }

 private:
  const std::function<bool()>& should_stop_;
  size_t count_ = 0;
};

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STOP_POLL_H_
