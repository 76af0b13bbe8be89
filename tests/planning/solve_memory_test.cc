// The solve's memory estimate and budget: the estimate is not below the bytes of the
// arrays a plan really holds, the budget refuses exactly above the estimate (before
// the per-node work), and the refusal says what took the memory.
#include "core/planning/solve_memory.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/mdp/gridworld.h"
#include "core/planning/plan.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/examples.h"
#include "tests/support/gridworld_families.h"
#include "tests/support/running_example.h"

namespace opportune::planning {
namespace {

using ::testing::HasSubstr;

template <typename Vector>
uint64_t BytesOf(const Vector& v) {
  return uint64_t{v.size()} * sizeof(v[0]);
}

// The plan's arrays that grow with the product, summed from their sizes.
uint64_t ArrayBytes(const Plan& plan) {
  const Product& p = plan.product();
  uint64_t bytes =
      BytesOf(p.choice_begin) + BytesOf(p.transition_begin) + BytesOf(p.successor) +
      BytesOf(p.state_of_choice) + BytesOf(p.model_state) + BytesOf(p.automaton_state) +
      BytesOf(plan.regions().node_of_state) + BytesOf(plan.regions().class_of_state);
  auto add = [&](const MaxReachabilityResult& r) {
    bytes += BytesOf(r.lo) + BytesOf(r.hi) + BytesOf(r.strategy);
  };
  if (plan.improvement_probability() != nullptr) add(*plan.improvement_probability());
  if (plan.node_probabilities() != nullptr) {
    for (const MaxReachabilityResult& r : *plan.node_probabilities()) add(r);
  }
  return bytes;
}

std::shared_ptr<const mdp::Mdp> Battery(int32_t n, int32_t capacity) {
  return std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(testing::WithBattery(n, capacity, 6)).value());
}

// `phases`, if given, receives the phases the solve started.
absl::StatusOr<std::shared_ptr<const Plan>> SolvePo2(
    std::shared_ptr<const mdp::Mdp> m, bool per_node, uint64_t budget,
    std::vector<std::string>* phases = nullptr) {
  SolveOptions options;
  if (phases != nullptr) {
    options.progress = [phases](absl::string_view phase, double) {
      phases->emplace_back(phase);
    };
  }
  options.improvement_probabilities = true;
  options.node_probabilities = per_node;
  options.max_solve_bytes = budget;
  return testing::SolveFromEverywhere(
      std::move(m), testing::AutomatonOf(testing::ReadExample("po2.pref")).value(),
      options);
}

TEST(SolveMemoryTest, TheEstimateCoversThePlansArraysAndItsShapeIsThePlans) {
  for (const auto& [n, capacity] :
       {std::pair{8, 4}, std::pair{16, 8}, std::pair{24, 12}}) {
    for (bool per_node : {false, true}) {
      const std::shared_ptr<const Plan> plan =
          SolvePo2(Battery(n, capacity), per_node, 0).value();
      const SolutionShape shape = plan->shape();
      EXPECT_EQ(shape.product_states, plan->product().num_states());
      EXPECT_EQ(shape.product_transitions, plan->product().num_transitions());
      EXPECT_EQ(shape.nodes, uint64_t(plan->regions().num_nodes()));
      EXPECT_EQ(shape.node_probabilities, per_node);
      EXPECT_GE(HeldBytes(shape), ArrayBytes(*plan)) << n << " per node " << per_node;
      EXPECT_GT(PeakSolveBytes(shape), HeldBytes(shape));
    }
  }
}

TEST(SolveMemoryTest, ABudgetRefusesExactlyAboveTheEstimateAndSaysWhy) {
  const std::shared_ptr<const mdp::Mdp> model = Battery(16, 8);
  const SolutionShape with = SolvePo2(model, true, 0).value()->shape();
  SolutionShape without = with;
  without.node_probabilities = false;
  ASSERT_GT(with.nodes, 2u);
  ASSERT_LT(PeakSolveBytes(without), PeakSolveBytes(with));

  // At the estimate: solved; a byte below: refused, blaming the per-node results.
  EXPECT_TRUE(SolvePo2(model, true, PeakSolveBytes(with)).ok());
  std::vector<std::string> phases;
  absl::StatusOr<std::shared_ptr<const Plan>> refused =
      SolvePo2(model, true, PeakSolveBytes(with) - 1, &phases);
  EXPECT_THAT(phases, ::testing::ElementsAre("product"));  // nothing per node began
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(refused.status().message(),
              HasSubstr(absl::StrCat(with.product_states, " product states")));
  EXPECT_THAT(refused.status().message(),
              HasSubstr(absl::StrCat(with.nodes, " preference nodes")));
  EXPECT_THAT(refused.status().message(), HasSubstr("fits without them"));
  EXPECT_EQ(refused.status().GetPayload(kSolveMemoryPayload).value(),
            "node_probabilities");
  // The same budget without them: solved.
  EXPECT_TRUE(SolvePo2(model, false, PeakSolveBytes(with) - 1).ok());

  // Below what even the solve without them takes: refused, blaming nothing optional.
  refused = SolvePo2(model, true, PeakSolveBytes(without) - 1);
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(refused.status().message(), HasSubstr("does not fit without them"));
  EXPECT_EQ(refused.status().GetPayload(kSolveMemoryPayload).value(), "");
  refused = SolvePo2(model, false, PeakSolveBytes(without) - 1);
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(refused.status().message(), ::testing::Not(HasSubstr("per-node")));
}

TEST(SolveMemoryTest, HugeShapesSaturateInsteadOfOverflowing) {
  SolutionShape huge;
  huge.product_states = uint64_t{1} << 40;
  huge.product_choices = uint64_t{1} << 42;
  huge.product_transitions = uint64_t{1} << 44;
  huge.nodes = uint64_t{1} << 40;  // states x nodes x 26 is far above 2^64
  huge.node_probabilities = true;
  EXPECT_EQ(HeldBytes(huge), UINT64_MAX);
  EXPECT_EQ(PeakSolveBytes(huge), UINT64_MAX);
  EXPECT_EQ(CheckSolveMemory(huge, UINT64_MAX - 1).code(),
            absl::StatusCode::kResourceExhausted);
  SolutionShape small;
  small.product_states = 10;
  EXPECT_EQ(HeldBytes(small), 240u);
  EXPECT_TRUE(CheckSolveMemory(small, 0).ok());  // no budget
}

}  // namespace
}  // namespace opportune::planning
