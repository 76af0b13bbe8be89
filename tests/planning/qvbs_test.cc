// The QVBS models exported by PRISM (tests/data/qvbs, copied from the shared
// benchmarks): they load, and both qualitative regions have exactly the sizes PRISM
// reports in that folder's README.
#include <ostream>
#include <string>

#include "core/mdp/prism_explicit.h"
#include "core/planning/qualitative.h"
#include "gtest/gtest.h"

namespace opportune::planning {
namespace {

struct Reference {
  const char* name;
  size_t states, choices, transitions;
  bool with_avoid;
  size_t almost_sure;
  size_t outside_positive;
};

// How GoogleTest names a parameter (in `ctest -N`, in failures): the model and its
// reference sizes, not the struct's bytes (which hold a pointer and so differ per run).
void PrintTo(const Reference& ref, std::ostream* out) {
  *out << ref.name << ": " << ref.states << " states, " << ref.choices << " choices, "
       << ref.transitions << " transitions";
}

TEST(QvbsParameter, PrintsAsTheModelAndItsSizes) {
  EXPECT_EQ(::testing::PrintToString(Reference{"zc", 3, 5, 7, false, 1, 2}),
            "zc: 3 states, 5 choices, 7 transitions");
}

class Qvbs : public ::testing::TestWithParam<Reference> {};

TEST_P(Qvbs, RegionsHaveThePrismSizes) {
  const Reference& ref = GetParam();
  const std::string base = std::string(OPPORTUNE_QVBS_DIR) + "/" + ref.name;
  absl::StatusOr<mdp::Mdp> m = mdp::ReadPrismExplicit(base + ".tra.xz", base + ".lab");
  ASSERT_TRUE(m.ok()) << m.status() << " (expected the QVBS models in "
                      << OPPORTUNE_QVBS_DIR << ")";
  EXPECT_EQ(m->num_states(), ref.states);
  EXPECT_EQ(m->num_choices(), ref.choices);
  EXPECT_EQ(m->num_transitions(), ref.transitions);
  auto label_set = [&](const std::string& label) {
    const int p = m->proposition_index(label);
    EXPECT_GE(p, 0) << label;
    Bitset set(m->num_states());
    for (StateIndex s = 0; s < m->num_states(); ++s) {
      if (((m->label(s) >> p) & 1) != 0) set.Set(s);
    }
    return set;
  };
  const Bitset target = label_set("target");
  const Bitset avoid = ref.with_avoid ? label_set("avoid") : Bitset();
  const ReachabilityQuery q{&target, ref.with_avoid ? &avoid : nullptr, nullptr};
  const Predecessors pred(*m);
  const ReachabilityResult as = AlmostSureRegion(*m, pred, q);
  const ReachabilityResult pos = PositiveRegion(*m, pred, q);
  EXPECT_EQ(as.region.Count(), ref.almost_sure);
  EXPECT_EQ(m->num_states() - pos.region.Count(), ref.outside_positive);
}

INSTANTIATE_TEST_SUITE_P(
    Prism, Qvbs,
    ::testing::Values(Reference{"zc", 307768, 569227, 712132, false, 56442, 87155},
                      Reference{"pz", 397435, 2145026, 2313746, false, 397435, 0},
                      Reference{"csma", 1460287, 1471059, 2396727, true, 710317, 31622},
                      Reference{"cons", 1258240, 5008128, 6236736, false, 583956, 27270}),
    [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace opportune::planning
