// SingleFlight: concurrent identical computations run once; waiters keep their own
// stop function; a failed leader does not fail its waiters.
#include "server/single_flight.h"

#include <atomic>
#include <thread>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gtest/gtest.h"
#include "tests/support/never_stop.h"

namespace opportune::server {
namespace {

using testing::NeverStop;

TEST(SingleFlightTest, ConcurrentCallersWithOneKeyComputeOnce) {
  SingleFlight<int> flight;
  std::atomic<int> computed{0};
  std::atomic<int> shared_count{0};
  std::vector<std::thread> callers;
  std::vector<int> results(8, 0);
  for (int i = 0; i < 8; ++i) {
    callers.emplace_back([&, i] {
      bool shared = false;
      absl::StatusOr<int> r = flight.Do(
          "key",
          [&]() -> absl::StatusOr<int> {
            ++computed;
            // Finish only once the 7 others joined (bounded: a hang would fail below).
            for (int spin = 0; spin < 10000 && flight.waiters("key") < 7; ++spin) {
              std::this_thread::sleep_for(std::chrono::milliseconds(1));
            }
            return 42;
          },
          NeverStop, &shared);
      results[size_t(i)] = r.value_or(-1);
      if (shared) ++shared_count;
    });
  }
  for (std::thread& t : callers) t.join();
  for (int r : results) EXPECT_EQ(r, 42);
  EXPECT_EQ(computed.load() + shared_count.load(), 8);
  EXPECT_EQ(computed.load(), 1);
  EXPECT_EQ(flight.in_flight(), 0u);
}

TEST(SingleFlightTest, DifferentKeysDoNotWaitForEachOther) {
  SingleFlight<int> flight;
  absl::Notification release;
  std::thread slow([&] {
    bool shared = false;
    EXPECT_EQ(*flight.Do(
                  "slow",
                  [&]() -> absl::StatusOr<int> {
                    release.WaitForNotification();
                    return 1;
                  },
                  NeverStop, &shared),
              1);
  });
  while (flight.in_flight() == 0) std::this_thread::yield();
  bool shared = true;
  EXPECT_EQ(*flight.Do(
                "fast", []() -> absl::StatusOr<int> { return 2; }, NeverStop, &shared),
            2);
  EXPECT_FALSE(shared);
  release.Notify();
  slow.join();
}

TEST(SingleFlightTest, AWaiterStopsOnItsOwnAndAFailedLeaderDoesNotFailOthers) {
  SingleFlight<int> flight;
  absl::Notification leader_started, release;
  std::thread leader([&] {
    bool shared = false;
    absl::StatusOr<int> r = flight.Do(
        "key",
        [&]() -> absl::StatusOr<int> {
          leader_started.Notify();
          release.WaitForNotification();
          return absl::DeadlineExceededError("the leader's own deadline");
        },
        NeverStop, &shared);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kDeadlineExceeded);
  });
  leader_started.WaitForNotification();
  // A waiter whose caller gives up returns its own status, the leader still running.
  bool shared = false;
  absl::StatusOr<int> cancelled = flight.Do(
      "key", []() -> absl::StatusOr<int> { return 7; },
      [] { return absl::CancelledError("the waiter's client went away"); }, &shared);
  EXPECT_EQ(cancelled.status().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(flight.in_flight(), 1u);
  // A waiter whose leader fails computes itself.
  std::atomic<bool> second_computed{false};
  std::thread waiter([&] {
    bool waiter_shared = true;
    absl::StatusOr<int> r = flight.Do(
        "key",
        [&]() -> absl::StatusOr<int> {
          second_computed = true;
          return 9;
        },
        NeverStop, &waiter_shared);
    EXPECT_EQ(r.value_or(-1), 9);
    EXPECT_FALSE(waiter_shared);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(second_computed.load());  // it waits for the leader first
  release.Notify();
  leader.join();
  waiter.join();
  EXPECT_TRUE(second_computed.load());
}

}  // namespace
}  // namespace opportune::server
