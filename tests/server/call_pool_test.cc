// CallPool: calls beyond the busy threads queue up to the bound, exactly, whatever
// the order in which threads start and callers arrive; beyond it they are refused
// with TOO_MANY_CALLS and the limits; what is queued runs, also at destruction.
#include "server/call_pool.h"

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"

namespace opportune::server {
namespace {

// Polls `done` for up to ten seconds.
template <typename Predicate>
bool Eventually(Predicate done) {
  for (int i = 0; i < 1000; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

void ExpectTooManyCalls(const absl::Status& s, int threads, size_t queued) {
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_EQ(rpc::ReasonOf(s), "TOO_MANY_CALLS") << s;
  EXPECT_EQ(rpc::MetadataOf(s, "max_call_threads"), std::to_string(threads)) << s;
  EXPECT_EQ(rpc::MetadataOf(s, "max_queued_calls"), std::to_string(queued)) << s;
}

TEST(CallPoolTest, ThreadsThenTheQueueThenRefusal) {
  CallPool pool({.max_threads = 2, .max_queued = 3});
  absl::Notification release;
  std::atomic<int> started{0};
  std::atomic<int> finished{0};
  auto blocking = [&] {
    return [&] {
      ++started;
      release.WaitForNotification();
      ++finished;
    };
  };
  // Accepted at once, before any thread has started: two for the threads, three
  // queued.
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(pool.Submit(blocking()).ok()) << i;
  ExpectTooManyCalls(pool.Submit(blocking()), 2, 3);
  ASSERT_TRUE(Eventually([&] { return started == 2; }));
  EXPECT_EQ(pool.busy(), 2);
  EXPECT_EQ(pool.threads(), 2);
  EXPECT_EQ(pool.queued(), 3u);
  ExpectTooManyCalls(pool.Submit(blocking()), 2, 3);

  release.Notify();
  ASSERT_TRUE(Eventually([&] { return finished == 5; }));
  EXPECT_EQ(started, 5);  // the refused ones never ran
  // Room again, once both threads are back from their calls (a call that has done its
  // work still holds its thread until it returns).
  ASSERT_TRUE(Eventually([&] { return pool.busy() == 0; }));
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(pool.Submit([&] { ++finished; }).ok());
  EXPECT_TRUE(Eventually([&] { return finished == 10; }));
  EXPECT_EQ(pool.threads(), 2);
}

TEST(CallPoolTest, WithoutAQueueOnlyTheThreadsTakeCalls) {
  CallPool pool({.max_threads = 1, .max_queued = 0});
  absl::Notification release;
  std::atomic<bool> ran{false};
  ASSERT_TRUE(pool.Submit([&] {
                    release.WaitForNotification();
                    ran = true;
                  })
                  .ok());
  ExpectTooManyCalls(pool.Submit([] {}), 1, 0);
  release.Notify();
  ASSERT_TRUE(Eventually([&] { return ran.load(); }));
  // The thread is idle again: it takes the next call.
  std::atomic<bool> again{false};
  ASSERT_TRUE(Eventually([&] { return pool.Submit([&] { again = true; }).ok(); }));
  EXPECT_TRUE(Eventually([&] { return again.load(); }));
}

// Callers on many threads at once, the pool's threads starting meanwhile: exactly
// threads + queue bound calls are accepted while none finishes.
TEST(CallPoolTest, ABurstFromManyThreadsIsAcceptedExactlyUpToTheBound) {
  for (int round = 0; round < 50; ++round) {
    auto pool =
        std::make_unique<CallPool>(CallPool::Options{.max_threads = 3, .max_queued = 5});
    absl::Notification release;
    std::atomic<int> accepted{0};
    std::atomic<int> refused{0};
    std::atomic<int> ran{0};
    std::vector<std::thread> callers;
    for (int i = 0; i < 16; ++i) {
      callers.emplace_back([&] {
        const absl::Status s = pool->Submit([&] {
          release.WaitForNotification();
          ++ran;
        });
        if (s.ok()) {
          ++accepted;
        } else {
          ExpectTooManyCalls(s, 3, 5);
          ++refused;
        }
      });
    }
    for (std::thread& t : callers) t.join();
    EXPECT_EQ(accepted, 8) << "round " << round;
    EXPECT_EQ(refused, 8) << "round " << round;
    release.Notify();
    pool.reset();  // runs what is queued, then joins
    EXPECT_EQ(ran, 8) << "round " << round;
  }
}

TEST(CallPoolTest, DestructionRunsWhatIsQueued) {
  std::atomic<int> ran{0};
  {
    CallPool pool({.max_threads = 1, .max_queued = 100});
    for (int i = 0; i < 100; ++i) {
      ASSERT_TRUE(pool.Submit([&] {
                        std::this_thread::sleep_for(std::chrono::microseconds(100));
                        ++ran;
                      })
                      .ok());
    }
  }
  EXPECT_EQ(ran, 100);
}

}  // namespace
}  // namespace opportune::server
