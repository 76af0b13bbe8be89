// The planner writes the product's arrays, solves the nodes' regions and runs the two
// improvement chains on several threads. The answer must not depend on how many: the
// product, every region, strategy, class and rank are compared between one thread and
// several on the benchmarks' battery family (many nodes). Cancellation still stops
// every parallel phase, and `should_stop` is never called by two threads at once.
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/string_view.h"
#include "core/mdp/gridworld.h"
#include "core/planning/plan.h"
#include "core/util/parallel_for.h"
#include "gtest/gtest.h"
#include "tests/support/gridworld_families.h"
#include "tests/support/running_example.h"

namespace opportune::planning {
namespace {

constexpr absl::string_view kFiveOutcomes =
    "outcome A = F a\noutcome B = F b\noutcome C = F c\noutcome D = F d\n"
    "outcome E = F e\nB > A\nC > A\nD > B\nE > C\n";

TEST(ParallelFor, CallsEveryIndexExactlyOnce) {
  for (const size_t count : {0, 1, 2, 7, 1000}) {
    for (const int threads : {0, 1, 2, 3, 16}) {
      std::vector<std::atomic<int>> calls(count);
      ParallelFor(count, threads, [&](size_t i) { calls[i].fetch_add(1); });
      for (size_t i = 0; i < count; ++i) {
        ASSERT_EQ(calls[i].load(), 1) << count << " items, " << threads << " threads";
      }
    }
  }
  EXPECT_GE(ResolveThreads(0), 1);
  EXPECT_EQ(ResolveThreads(3), 3);
}

// Plays a system that refuses threads after `left` more starts, while in scope.
class RefuseThreadStarts {
 public:
  explicit RefuseThreadStarts(int left) { ThreadStartsLeftForTesting() = left; }
  ~RefuseThreadStarts() { ThreadStartsLeftForTesting() = -1; }
  RefuseThreadStarts(const RefuseThreadStarts&) = delete;
  RefuseThreadStarts& operator=(const RefuseThreadStarts&) = delete;
};

// Under a pids limit std::thread throws; a helper that could not start left the
// vector of threads joinable on unwinding (std::terminate) before.
TEST(ParallelFor, RefusedThreadStartsStillCallEveryIndexOnce) {
  for (const int left : {0, 1, 2}) {
    const RefuseThreadStarts refuse(left);
    std::vector<std::atomic<int>> calls(1000);
    ParallelFor(calls.size(), 8, [&](size_t i) { calls[i].fetch_add(1); });
    for (size_t i = 0; i < calls.size(); ++i) {
      ASSERT_EQ(calls[i].load(), 1) << left << " starts left, item " << i;
    }
  }
}

TEST(RunTogether, RefusedThreadStartsRunNoPartAndSaySo) {
  for (const int left : {0, 1, 2}) {
    const RefuseThreadStarts refuse(left);
    std::atomic<int> calls{0};
    EXPECT_FALSE(RunTogether(4, [&](size_t) { ++calls; })) << left;
    EXPECT_EQ(calls.load(), 0) << left;
  }
  std::atomic<int> calls{0};
  EXPECT_TRUE(RunTogether(4, [&](size_t) { ++calls; }));
  EXPECT_EQ(calls.load(), 4);
}

void ExpectSameReachability(const ReachabilityResult& a, const ReachabilityResult& b,
                            size_t num_states, const std::string& what) {
  ASSERT_TRUE(a.region == b.region) << what;
  ASSERT_TRUE(a.permissive == b.permissive) << what;
  ASSERT_TRUE(a.positive == b.positive) << what;
  for (size_t s = 0; s < num_states; ++s) {
    ASSERT_EQ(a.strategy[s], b.strategy[s]) << what << ", state " << s;
  }
}

void ExpectSamePlan(const Plan& a, const Plan& b) {
  const size_t n = a.product().num_states();
  const Product& pa = a.product();
  const Product& pb = b.product();
  ASSERT_TRUE(pa.choice_begin == pb.choice_begin);
  ASSERT_TRUE(pa.transition_begin == pb.transition_begin);
  ASSERT_TRUE(pa.successor == pb.successor);
  ASSERT_TRUE(pa.state_of_choice == pb.state_of_choice);
  ASSERT_TRUE(pa.model_state == pb.model_state);
  ASSERT_TRUE(pa.automaton_state == pb.automaton_state);
  ASSERT_EQ(pa.initial_states, pb.initial_states);
  const NodeRegions& ra = a.regions();
  const NodeRegions& rb = b.regions();
  ASSERT_EQ(ra.nodes, rb.nodes);
  for (int w = 0; w < ra.num_nodes(); ++w) {
    ExpectSameReachability(ra.almost_sure[w], rb.almost_sure[w], n,
                           "node " + std::to_string(w));
    ASSERT_TRUE(ra.positive[w] == rb.positive[w]) << "node " << w;
  }
  ASSERT_TRUE(ra.class_of_state == rb.class_of_state);
  ASSERT_EQ(ra.class_z, rb.class_z);
  ASSERT_EQ(ra.improves, rb.improves);
  const ImprovementSolution& ia = a.improvement();
  const ImprovementSolution& ib = b.improvement();
  ASSERT_TRUE(ia.enabled == ib.enabled);
  ExpectSameReachability(ia.spi, ib.spi, n, "SPI");
  ExpectSameReachability(ia.sasi, ib.sasi, n, "SASI");
  ASSERT_TRUE(ia.guaranteed == ib.guaranteed);
  ASSERT_TRUE(ia.possible == ib.possible);
}

std::shared_ptr<const mdp::Mdp> BatteryWorld(int32_t n) {
  absl::StatusOr<mdp::Mdp> m = mdp::BuildGridworld(testing::WithBattery(n, n, 5));
  EXPECT_TRUE(m.ok()) << m.status();
  return std::make_shared<const mdp::Mdp>(*std::move(m));
}

TEST(ParallelSolve, ThreadsDoNotChangeTheAnswer) {
  auto automaton = testing::AutomatonOf(std::string(kFiveOutcomes));
  ASSERT_TRUE(automaton.ok()) << automaton.status();
  for (const int32_t size : {8, 14, 20}) {
    const std::shared_ptr<const mdp::Mdp> model = BatteryWorld(size);
    SolveOptions one;
    one.threads = 1;
    absl::StatusOr<std::shared_ptr<const Plan>> single =
        Plan::Solve(model, *automaton, one);
    ASSERT_TRUE(single.ok()) << single.status();
    ASSERT_GE((*single)->regions().num_nodes(), 3) << "too few nodes to share out";
    for (const int threads : {2, 3, 8}) {
      SolveOptions many;
      many.threads = threads;
      absl::StatusOr<std::shared_ptr<const Plan>> parallel =
          Plan::Solve(model, *automaton, many);
      ASSERT_TRUE(parallel.ok()) << parallel.status();
      SCOPED_TRACE("battery world " + std::to_string(size) + ", " +
                   std::to_string(threads) + " threads");
      ExpectSamePlan(**single, **parallel);
    }
  }
}

// The product's sweep, the nodes' regions and the chains on a system that gives fewer
// threads than asked (none at all, one, three): the same plan.
TEST(ParallelSolve, RefusedThreadsDoNotChangeTheAnswer) {
  auto automaton = testing::AutomatonOf(std::string(kFiveOutcomes));
  ASSERT_TRUE(automaton.ok()) << automaton.status();
  const std::shared_ptr<const mdp::Mdp> model = BatteryWorld(20);
  SolveOptions one;
  one.threads = 1;
  absl::StatusOr<std::shared_ptr<const Plan>> single =
      Plan::Solve(model, *automaton, one);
  ASSERT_TRUE(single.ok()) << single.status();
  for (const int left : {0, 1, 3}) {
    const RefuseThreadStarts refuse(left);
    SolveOptions many;
    many.threads = 8;
    absl::StatusOr<std::shared_ptr<const Plan>> parallel =
        Plan::Solve(model, *automaton, many);
    ASSERT_TRUE(parallel.ok()) << parallel.status();
    SCOPED_TRACE(std::to_string(left) + " thread starts left");
    ExpectSamePlan(**single, **parallel);
  }
}

// should_stop counts its calls without a lock: the planner must serialize them. It
// answers "stop" once the given phase has begun, after a few calls in it.
struct StopInPhase {
  std::string phase;
  bool in_phase = false;
  int calls_in_phase = 0;
  std::atomic<int> inside{0};
  bool overlapped = false;
};

TEST(ParallelSolve, CancellationStopsEveryParallelPhase) {
  auto automaton = testing::AutomatonOf(std::string(kFiveOutcomes));
  ASSERT_TRUE(automaton.ok()) << automaton.status();
  const std::shared_ptr<const mdp::Mdp> model = BatteryWorld(14);
  for (const std::string phase : {"node regions", "improvement"}) {
    for (const int after : {0, 1, 3}) {
      StopInPhase stop;
      stop.phase = phase;
      SolveOptions options;
      options.threads = 4;
      options.progress = [&](absl::string_view name, double) {
        stop.in_phase = stop.in_phase || name == stop.phase;
      };
      options.should_stop = [&] {
        if (stop.inside.fetch_add(1) != 0) stop.overlapped = true;
        // Long enough that unserialized calls from the 4 threads would overlap.
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        const bool answer = stop.in_phase && stop.calls_in_phase++ >= after;
        stop.inside.fetch_sub(1);
        return answer;
      };
      absl::StatusOr<std::shared_ptr<const Plan>> plan =
          Plan::Solve(model, *automaton, options);
      SCOPED_TRACE(phase + ", stop after " + std::to_string(after) + " calls");
      ASSERT_FALSE(plan.ok());
      EXPECT_EQ(plan.status().code(), absl::StatusCode::kCancelled) << plan.status();
      EXPECT_FALSE(stop.overlapped) << "should_stop was called by two threads at once";
    }
  }
}

}  // namespace
}  // namespace opportune::planning
