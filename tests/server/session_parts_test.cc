// The parts of SessionManager, alone: the specification compiler with its cache, and
// the plan solver with its limits and cache, without gRPC or a server process.
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/planning/solve_memory.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/memory_budget.h"
#include "server/plan_solver.h"
#include "server/session_store.h"
#include "server/specification_compiler.h"
#include "server/stored_answer.h"
#include "server/update_sequence.h"
#include "tests/server/server_process.h"
#include "tests/support/never_stop.h"

namespace opportune::server {
namespace {

using testing::NeverStop;

v1::Specification Spec(const std::string& text) {
  v1::Specification spec;
  spec.set_text(text);
  spec.set_name("test.pref");
  return spec;
}

TEST(SpecificationCompilerTest, EqualSpecificationsShareOneAutomatonAndNamesMatter) {
  SpecificationCompiler compiler(uint64_t{1} << 20);
  const auto first = compiler.Compile(Spec("outcome A = F a\noutcome B = F b\nB > A\n"),
                                      "specification", NeverStop);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->cache_hit);
  // The same preference written differently: the canonical hash is equal.
  const auto again =
      compiler.Compile(Spec("# reordered\noutcome B = F b\noutcome A = F a\nB > A\n"),
                       "specification", NeverStop);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->cache_hit);
  EXPECT_EQ(again->automaton, first->automaton);
  // Other names show in node names: another automaton.
  const auto renamed = compiler.Compile(Spec("outcome X = F a\noutcome B = F b\nB > X\n"),
                                        "specification", NeverStop);
  ASSERT_TRUE(renamed.ok()) << renamed.status();
  EXPECT_FALSE(renamed->cache_hit);
  EXPECT_EQ(compiler.Counts().entries, 2u);
}

TEST(SpecificationCompilerTest, FaultsNameTheFieldAndValidateAnswersWithThePosition) {
  SpecificationCompiler compiler(uint64_t{1} << 20);
  const auto bad =
      compiler.Compile(Spec("outcome A = F (a\n"), "specification", NeverStop);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(rpc::ReasonOf(bad.status()), "BAD_SPECIFICATION");
  EXPECT_EQ(rpc::FieldOf(bad.status()), "specification.text");
  const auto answer = compiler.Validate(Spec("outcome A = F a\nA > Z\n"), NeverStop);
  ASSERT_TRUE(answer.ok()) << answer.status();
  EXPECT_FALSE(answer->valid());
  EXPECT_EQ(answer->line(), 2);
  EXPECT_GT(answer->column(), 0);
}

// ValidateSpecification lists the nodes the same way whatever sessions did with the
// cached automaton it shares.
TEST(SpecificationCompilerTest, ValidateDoesNotDependOnWhatSessionsExplored) {
  const std::string po2 = testing::ReadExample("po2.pref");
  SpecificationCompiler fresh(uint64_t{1} << 20);
  const auto expected = fresh.Validate(Spec(po2), NeverStop);
  ASSERT_TRUE(expected.ok() && expected->valid());
  SpecificationCompiler used(uint64_t{1} << 20);
  const auto compiled = used.Compile(Spec(po2), "specification", NeverStop);
  ASSERT_TRUE(compiled.ok());
  const preferences::PreferenceAutomaton& a = *compiled->automaton;
  for (const char* p : {"f", "d", "c", "a"}) a.Step(a.initial(), a.LabelOf({p}));
  const auto answer = used.Validate(Spec(po2), NeverStop);
  ASSERT_TRUE(answer.ok() && answer->valid());
  ASSERT_EQ(answer->nodes_size(), 6);
  for (int n = 0; n < answer->nodes_size(); ++n) {
    EXPECT_EQ(answer->nodes(n), expected->nodes(n)) << n;
  }
}

TEST(PlanSolverTest, OptionsAreCheckedAgainstTheLimitsAndPlansAreCached) {
  std::unique_ptr<SessionStore> store = NewMemorySessionStore();
  ServerLimits limits;
  limits.max_product_states = 100000;
  SpecificationCompiler compiler(limits.automaton_cache_bytes);
  MemoryBudget memory(uint64_t{1} << 32);
  PlanSolver solver(*store, compiler, limits, memory, nullptr);

  v1::CreateSessionRequest request = testing::RunningExampleRequest("po1.pref");
  v1::CreateSessionRequest bad = request;
  bad.mutable_options()->set_max_rank(65);
  EXPECT_EQ(rpc::FieldOf(solver.Solve(bad, nullptr, NeverStop).status()),
            "options.max_rank");
  bad = request;
  bad.mutable_options()->set_max_product_states(100001);
  EXPECT_EQ(rpc::ReasonOf(solver.Solve(bad, nullptr, NeverStop).status()),
            "PRODUCT_TOO_LARGE");
  bad = request;
  bad.mutable_options()->set_mode(static_cast<v1::Mode>(7));
  EXPECT_EQ(rpc::FieldOf(solver.Solve(bad, nullptr, NeverStop).status()), "options.mode");

  absl::StatusOr<SolvedPlan> first = solver.Solve(request, nullptr, NeverStop);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->plan_cache_hit);
  absl::StatusOr<SolvedPlan> second = solver.Solve(request, nullptr, NeverStop);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_TRUE(second->plan_cache_hit);
  EXPECT_TRUE(second->automaton_cache_hit);
  EXPECT_EQ(second->plan, first->plan);
  // A cached plan obeys a smaller limit like a fresh solve would.
  v1::CreateSessionRequest small = request;
  small.mutable_options()->set_max_product_states(10);
  EXPECT_EQ(rpc::ReasonOf(solver.Solve(small, nullptr, NeverStop).status()),
            "PRODUCT_TOO_LARGE");
}

// Every (current, seq) pair near a robot's position, and the two fingerprints.
TEST(UpdateSequenceTest, ApplyReplayOrRefuseWithWhereToResume) {
  for (uint64_t current : {uint64_t{0}, uint64_t{1}, uint64_t{7}}) {
    for (uint64_t seq = 0; seq <= current + 3; ++seq) {
      const auto same = CheckSequence("r", current, seq, "fp", "fp");
      const auto other = CheckSequence("r", current, seq, "fp", "fp2");
      const auto unknown = CheckSequence("r", current, seq, "", "fp2");
      if (seq == current + 1) {
        EXPECT_EQ(*same, SequenceStep::kApply);
        EXPECT_EQ(*other, SequenceStep::kApply);
        continue;
      }
      if (seq == current) {
        EXPECT_EQ(*same, SequenceStep::kReplay);
        EXPECT_EQ(*unknown, SequenceStep::kReplay);  // stored before fingerprints
        ASSERT_FALSE(other.ok());
        EXPECT_EQ(rpc::ReasonOf(other.status()), "SEQUENCE_REUSED");
        continue;
      }
      ASSERT_FALSE(same.ok()) << current << " " << seq;
      EXPECT_EQ(same.status().code(), absl::StatusCode::kFailedPrecondition);
      EXPECT_EQ(rpc::ReasonOf(same.status()),
                seq < current ? "STALE_SEQUENCE" : "SKIPPED_SEQUENCE");
      EXPECT_EQ(rpc::FieldOf(same.status()), "seq");
      EXPECT_EQ(rpc::MetadataOf(same.status(), "expected_seq"),
                absl::StrCat(current + 1));
      EXPECT_EQ(rpc::MetadataOf(same.status(), "current_seq"), absl::StrCat(current));
    }
  }
  // The largest seq: nothing follows it, and nothing wraps around to 0.
  const auto last = CheckSequence("r", UINT64_MAX, 0, "", "fp");
  EXPECT_EQ(rpc::ReasonOf(last.status()), "STALE_SEQUENCE");
  EXPECT_EQ(rpc::MetadataOf(last.status(), "expected_seq"), "none");
}

// Fingerprints are stored with each robot's last answer: a retry after an upgrade
// must hash to what the server before it stored. The SHA-256 of the length-prefixed
// payload, as `printf '7:x=1,y=2:5:north:observe' | sha256sum` computes it.
TEST(UpdateSequenceTest, FingerprintsAreTheSha256OfTheLengthPrefixedPayload) {
  v1::GetActionRequest update;
  update.set_state("x=1,y=2");
  update.set_action("north");
  EXPECT_EQ(UpdateFingerprint(update),
            "0f11eb6f20e3d9ac3fc29293ea4eea8d5dc07455a98b2b58626042b107d0b2ef");
  v1::GetActionRequest resync;
  resync.set_state("1,2");
  resync.set_resync(true);
  EXPECT_EQ(UpdateFingerprint(resync),
            "d16c89643a73db8b997cee6df5ac85f29f96b6b8448489e64dc63e7e59b57443");
  // The session, robot, seq and what the answer carries are no part of the payload.
  update.set_session_id("s");
  update.set_robot_id("r");
  update.set_seq(9);
  update.set_with_node_probabilities(true);
  EXPECT_EQ(UpdateFingerprint(update),
            "0f11eb6f20e3d9ac3fc29293ea4eea8d5dc07455a98b2b58626042b107d0b2ef");
}

TEST(MemoryBudgetTest, ReservesRefusesAndGivesBack) {
  MemoryBudget budget(1000);
  absl::StatusOr<MemoryLease> a = budget.Reserve(600, "a");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(budget.used(), 600u);
  absl::StatusOr<MemoryLease> b = budget.Reserve(401, "this solve");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(rpc::ReasonOf(b.status()), "MEMORY_BUDGET");
  EXPECT_EQ(rpc::MetadataOf(b.status(), "available_bytes"), "400");
  EXPECT_EQ(rpc::MetadataOf(b.status(), "needed_bytes"), "401");
  EXPECT_NE(b.status().message().find("this solve would take"), absl::string_view::npos);
  EXPECT_TRUE(budget.Reserve(400, "c").ok());  // and given back at once
  a->ShrinkTo(100);
  EXPECT_EQ(budget.used(), 100u);
  MemoryLease moved = *std::move(a);
  EXPECT_EQ(budget.used(), 100u);
  moved.Release();
  EXPECT_EQ(budget.used(), 0u);
  EXPECT_FALSE(budget.Reserve(1001, "x").ok());
  EXPECT_FALSE(budget.Reserve(~uint64_t{0}, "x").ok());  // no overflow
  // A lease outliving its budget gives back harmlessly.
  MemoryLease orphan;
  {
    MemoryBudget gone(10);
    orphan = gone.Reserve(10, "x").value();
  }
  orphan.Release();
  // Concurrent reservations never pass the total.
  MemoryBudget shared(100);
  std::atomic<uint64_t> peak{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 2000; ++i) {
        absl::StatusOr<MemoryLease> l = shared.Reserve(30, "x");
        uint64_t u = shared.used();
        uint64_t p = peak.load();
        while (u > p && !peak.compare_exchange_weak(p, u)) {
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_LE(peak.load(), 100u);
  EXPECT_EQ(shared.used(), 0u);
  EXPECT_GT(DefaultMemoryBudgetBytes(), 0u);
}

TEST(PlanSolverTest, ThePlansOfAProcessFitItsMemoryBudget) {
  std::unique_ptr<SessionStore> store = NewMemorySessionStore();
  ServerLimits limits;
  SpecificationCompiler compiler(limits.automaton_cache_bytes);
  // Distinct plans (by their starts) of the running example.
  auto request = [](int i) {
    v1::CreateSessionRequest r = testing::RunningExampleRequest("po2.pref");
    r.mutable_options()->add_starts(
        std::vector<std::string>{"x=2,y=1,battery=4", "x=0,y=0,battery=4",
                                 "x=2,y=3,battery=3", "x=1,y=1,battery=2"}[size_t(i)]);
    return r;
  };
  MemoryBudget probe(uint64_t{1} << 32);
  uint64_t per_plan = 0;
  {
    PlanSolver solver(*store, compiler, limits, probe, nullptr);
    std::shared_ptr<const planning::Plan> plan =
        solver.Solve(request(0), nullptr, testing::NeverStop).value().plan;
    per_plan = probe.used();
    EXPECT_EQ(per_plan, planning::HeldBytes(plan->shape()));
  }
  EXPECT_EQ(probe.used(), 0u);  // solver, cache and plan gone: all given back
  ASSERT_GT(per_plan, 0u);
  // Room for a little over two plans (the plans differ by a few states only).
  MemoryBudget budget(per_plan * 5 / 2);
  PlanSolver solver(*store, compiler, limits, budget, nullptr);
  std::vector<std::shared_ptr<const planning::Plan>> sessions;
  for (int i = 0; i < 2; ++i) {
    absl::StatusOr<SolvedPlan> s = solver.Solve(request(i), nullptr, testing::NeverStop);
    ASSERT_TRUE(s.ok()) << s.status();
    sessions.push_back(s->plan);
  }
  absl::StatusOr<SolvedPlan> refused =
      solver.Solve(request(2), nullptr, testing::NeverStop);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(rpc::ReasonOf(refused.status()), "MEMORY_BUDGET") << refused.status();
  // A session gone leaves its plan in the cache only: a new solve evicts it.
  sessions.pop_back();
  absl::StatusOr<SolvedPlan> fits = solver.Solve(request(2), nullptr, testing::NeverStop);
  ASSERT_TRUE(fits.ok()) << fits.status();
  EXPECT_FALSE(fits->plan_cache_hit);
  sessions.push_back(fits->plan);
  // The same session twice is one plan, charged once.
  const uint64_t before = budget.used();
  absl::StatusOr<SolvedPlan> again =
      solver.Solve(request(2), nullptr, testing::NeverStop);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->plan_cache_hit);
  EXPECT_EQ(budget.used(), before);
  EXPECT_LE(budget.used(), budget.total());
}

}  // namespace
}  // namespace opportune::server
