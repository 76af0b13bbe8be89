// Specifications (both formats), processing into a preference order, its semantics,
// every inconsistency kind, and the canonical hash.
#include "core/preferences/preference_order.h"

#include <string>

#include "core/preferences/specification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/examples.h"

namespace opportune::preferences {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

using testing::ReadExample;

absl::StatusOr<PreferenceOrder> Process(const std::string& text) {
  absl::StatusOr<Specification> spec = ParseSpecification(text, "test.pref");
  if (!spec.ok()) return spec.status();
  return BuildPreferenceOrder(*spec);
}

// Index of the merged outcome with this label.
int Index(const PreferenceOrder& order, const std::string& label) {
  for (int i = 0; i < order.size(); ++i) {
    if (order.outcome(i).Label() == label) return i;
  }
  ADD_FAILURE() << "no outcome " << label;
  return -1;
}
OutcomeSet Set(const PreferenceOrder& order, std::initializer_list<const char*> labels) {
  OutcomeSet s = 0;
  for (const char* l : labels) s |= OutcomeSet{1} << Index(order, l);
  return s;
}

TEST(PreferenceOrder, Po1) {
  absl::StatusOr<PreferenceOrder> order = Process(ReadExample("po1.pref"));
  ASSERT_TRUE(order.ok()) << order.status();
  ASSERT_EQ(order->size(), 3);
  const int a = Index(*order, "A"), b = Index(*order, "B"), e = Index(*order, "E");
  EXPECT_TRUE(order->Prefers(b, a));
  EXPECT_TRUE(order->Prefers(e, a));
  EXPECT_FALSE(order->Prefers(b, e));
  EXPECT_FALSE(order->Prefers(e, b));
  EXPECT_FALSE(order->Prefers(a, b));
  // Notes, section 1: MP keeps what nothing satisfied beats.
  EXPECT_EQ(order->MostPreferred(Set(*order, {"A", "B"})), Set(*order, {"B"}));
  EXPECT_EQ(order->MostPreferred(Set(*order, {"A", "B", "E"})), Set(*order, {"B", "E"}));
  EXPECT_EQ(order->Compare(Set(*order, {"B"}), Set(*order, {"A"})), Verdict::kBetter);
  EXPECT_EQ(order->Compare(Set(*order, {"A"}), Set(*order, {"E"})), Verdict::kWorse);
  EXPECT_EQ(order->Compare(Set(*order, {"B"}), Set(*order, {"E"})),
            Verdict::kIncomparable);
  EXPECT_EQ(order->Compare(Set(*order, {"A", "B"}), Set(*order, {"B"})),
            Verdict::kIndifferent);
  // {B, E} is not better than {B}: no outcome of MP{B,E} beats B.
  EXPECT_EQ(order->Compare(Set(*order, {"B", "E"}), Set(*order, {"B"})),
            Verdict::kIncomparable);
  // Completion minimal: nothing satisfied is below everything.
  EXPECT_EQ(order->Compare(0, Set(*order, {"A"})), Verdict::kWorse);
  EXPECT_EQ(order->Compare(0, 0), Verdict::kIndifferent);
}

TEST(PreferenceOrder, Po2MergesIndifferentOutcomesAndClosesTransitively) {
  absl::StatusOr<PreferenceOrder> order = Process(ReadExample("po2.pref"));
  ASSERT_TRUE(order.ok()) << order.status();
  ASSERT_EQ(order->size(), 4);  // A, B~C, D, F
  const int a = Index(*order, "A"), bc = Index(*order, "B~C"), d = Index(*order, "D"),
            f = Index(*order, "F");
  EXPECT_TRUE(order->Prefers(bc, a));
  EXPECT_TRUE(order->Prefers(d, bc));
  EXPECT_TRUE(order->Prefers(f, bc));  // F > C and C ~ B
  EXPECT_TRUE(order->Prefers(d, a));   // by transitivity
  EXPECT_TRUE(order->Prefers(f, a));
  EXPECT_FALSE(order->Prefers(d, f));
  EXPECT_FALSE(order->Prefers(f, d));
  EXPECT_THAT(order->outcome(bc).formula, HasSubstr("|"));
  // The paper's semantics example (with the eventually-formulas it silently uses, see
  // the notes, section 5): {A, D, F} against {B~C}.
  EXPECT_EQ(order->MostPreferred(Set(*order, {"A", "D", "F"})), Set(*order, {"D", "F"}));
  EXPECT_EQ(order->Compare(Set(*order, {"A", "D", "F"}), Set(*order, {"B~C"})),
            Verdict::kBetter);
}

TEST(PreferenceOrder, CompletionIncomparableAndNone) {
  for (const char* c : {"incomparable", "none"}) {
    absl::StatusOr<PreferenceOrder> order = Process(
        std::string("outcome A = F a\noutcome B = F b\nB > A\ncompletion = ") + c);
    ASSERT_TRUE(order.ok()) << order.status();
    EXPECT_EQ(order->Compare(0, Set(*order, {"A"})), Verdict::kIncomparable) << c;
  }
}

TEST(PreferenceOrder, SameHashForTheSamePreferencesWrittenDifferently) {
  absl::StatusOr<PreferenceOrder> po1 = Process(ReadExample("po1.pref"));
  absl::StatusOr<PreferenceOrder> po1x = Process(ReadExample("po1.prefscltl"));
  absl::StatusOr<PreferenceOrder> po2 = Process(ReadExample("po2.pref"));
  absl::StatusOr<PreferenceOrder> po2x = Process(ReadExample("po2.prefscltl"));
  ASSERT_TRUE(po1.ok() && po1x.ok() && po2.ok() && po2x.ok());
  EXPECT_EQ(po1->hash(), po1x->hash());
  EXPECT_EQ(po2->hash(), po2x->hash());
  EXPECT_NE(po1->hash(), po2->hash());
  EXPECT_EQ(po1->hash().size(), 32u);
  // Other names, order, spelling of formulas, redundant and weak relations.
  absl::StatusOr<PreferenceOrder> rewritten = Process(
      "outcome east = F e\noutcome b = F (b)\noutcome a = true U a\n"
      "east >= a\nb > a\nb || east\n");
  ASSERT_TRUE(rewritten.ok()) << rewritten.status();
  EXPECT_EQ(rewritten->hash(), po1->hash()) << rewritten->canonical_form() << "\nvs\n"
                                            << po1->canonical_form();
  absl::StatusOr<PreferenceOrder> po2_rewritten = Process(
      "outcome F = !(a | b | c | d) U f\noutcome C = !(b | a | f | d) U c\n"
      "outcome A = !(f | d | c | b) U a\noutcome D = !(a | b | c | f) U d\n"
      "outcome B = !(a | c | d | f) U b\n"
      "C ~ B > A\nF > B\nD > C\nD > A\nF > A\n");
  ASSERT_TRUE(po2_rewritten.ok()) << po2_rewritten.status();
  EXPECT_EQ(po2_rewritten->hash(), po2->hash());
  // A different completion is a different specification.
  absl::StatusOr<PreferenceOrder> other =
      Process(ReadExample("po1.pref") + "\ncompletion = none\n");
  ASSERT_TRUE(other.ok());
  EXPECT_NE(other->hash(), po1->hash());
}

struct BadSpec {
  const char* name;
  std::string text;
  std::vector<std::string> mentions;
};

TEST(PreferenceOrder, EveryInconsistencyNamesTheOutcomesAndLines) {
  const std::vector<BadSpec> cases = {
      {"cycle",
       "outcome a = F a\noutcome b = F b\noutcome c = F c\na > b\nb > c\nc > a\n",
       {"test.pref:", "cycle", "`a`", "`b`", "`c`", "lines"}},
      {"indifferent and strict",
       "outcome a = F a\noutcome b = F b\na ~ b\na > b\n",
       {"test.pref:4:3: error:", "`a` > `b` (line 4)", "indifference", "~ on line 3"}},
      {"incomparable but derived",
       "outcome a = F a\noutcome b = F b\noutcome c = F c\na > c\nc > b\na <> b\n",
       {"test.pref:6:3: error:", "`a` <> `b` (line 6)", "`a` > `c` > `b`", "lines 4, 5"}},
      {"incomparable but indifferent",
       "outcome a = F a\noutcome b = F b\na ~ b\na <> b\n",
       {"test.pref:4:3:", "`a` <> `b`", "indifference"}},
      {"strict against weak converse",
       "outcome a = F a\noutcome b = F b\na > b\nb >= a\n",
       {"test.pref:3:3:", "`a` > `b` (line 3)", "`b` >= `a` (line 4)"}},
      {"unknown name",
       "outcome a = F a\na > zed\n",
       {"test.pref:2:5: error:", "unknown outcome `zed`"}},
      {"duplicate name",
       "outcome a = F a\noutcome a = F b\n",
       {"test.pref:2:9: error:", "duplicate outcome `a`", "line 1"}},
      {"formula does not parse",
       "outcome a = F a\noutcome b = F (b &\n",
       {"test.pref:2:19: error:", "in outcome `b`", "unexpected end of input"}},
      {"formula not co-safe",
       "outcome a = F a\noutcome b = F a & G b\n",
       {"test.pref:2:19: error:", "in outcome `b`", "not syntactically co-safe"}},
      {"empty", "# nothing\n\n", {"test.pref:1:1: error:", "empty specification"}},
      {"same formula, not indifferent",
       "outcome a = F a\noutcome b = F (a)\n",
       {"`a` and `b` have the same formula"}},
      {"self relation", "outcome a = F a\na > a\n", {"related to itself"}},
      {"bad relation",
       "outcome a = F a\noutcome b = F b\na >> b\n",
       {"test.pref:3:4:", "expected an outcome name"}},
      {"bad completion",
       "outcome a = F a\ncompletion = maximal\n",
       {"test.pref:2:14:", "`minimal`, `incomparable` or `none`"}},
      {"missing formula", "outcome a =\n", {"test.pref:1:", "has no formula"}},
      {"exchange: count",
       "prefscltl x\nF a\n",
       {"test.pref:1:11:", "number of formulas"}},
      {"exchange: too few formulas", "prefscltl 3\nF a\nF b\n", {"announces 3 formulas"}},
      {"exchange: index",
       "prefscltl 2\nF a\nF b\n>, 0, 2\n",
       {"test.pref:4:7:", "index from 0 to 1"}},
      {"exchange: operator",
       "prefscltl 2\nF a\nF b\n>>, 0, 1\n",
       {"test.pref:4:1:", "unknown relation `>>`"}},
      {"exchange: fields", "prefscltl 2\nF a\nF b\nF c\n", {"expected `op, i, j`"}},
      {"exchange: cycle",
       "prefscltl 2\nF a\nF b\n>, 0, 1\n>, 1, 0\n",
       {"cycle", "`phi0`", "`phi1`"}},
  };
  for (const BadSpec& c : cases) {
    SCOPED_TRACE(c.name);
    absl::StatusOr<PreferenceOrder> order = Process(c.text);
    ASSERT_FALSE(order.ok());
    EXPECT_EQ(order.status().code(), absl::StatusCode::kInvalidArgument);
    for (const std::string& m : c.mentions) {
      EXPECT_THAT(std::string(order.status().message()), HasSubstr(m));
    }
    EXPECT_THAT(std::string(order.status().message()),
                AllOf(HasSubstr("^"), HasSubstr("\n")));
  }
}

}  // namespace
}  // namespace opportune::preferences
