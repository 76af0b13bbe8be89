#include "core/preferences/preference_order.h"

#include <algorithm>
#include <deque>
#include <numeric>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/logic/formula_error.h"
#include "core/logic/scltl.h"
#include "core/util/bounded_text.h"

namespace opportune::preferences {

absl::string_view VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kBetter:
      return "better";
    case Verdict::kWorse:
      return "worse";
    case Verdict::kIndifferent:
      return "indifferent";
    case Verdict::kIncomparable:
      return "incomparable";
  }
  return "?";
}

namespace {

// Two independent 64-bit FNV-1a streams: stable across runs, platforms and builds.
std::string StableHash(absl::string_view text) {
  uint64_t h1 = 0xcbf29ce484222325ULL;
  uint64_t h2 = 0x84222325cbf29ce4ULL;
  for (unsigned char c : text) {
    h1 = (h1 ^ c) * 0x100000001b3ULL;
    h2 = (h2 ^ (c + 0x5bu)) * 0x100000001b3ULL;
    h2 ^= h2 >> 29;
  }
  return absl::StrFormat("%016x%016x", h1, h2);
}

}  // namespace

std::string MergedOutcome::Label() const { return absl::StrJoin(names, "~"); }

PreferenceOrder::PreferenceOrder(Parts parts)
    : outcomes_(std::move(parts.outcomes)),
      worse_than_(std::move(parts.worse_than)),
      better_than_(outcomes_.size(), 0),
      completion_(parts.completion) {
  const int k = size();
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) {
      if (Prefers(i, j)) better_than_[j] |= OutcomeSet{1} << i;
    }
  }
  canonical_form_ = absl::StrCat("opportune-preferences v1\ncompletion ",
                                 CompletionName(completion_), "\n");
  for (int i = 0; i < k; ++i) {
    absl::StrAppend(&canonical_form_, "outcome ", i, " ", outcomes_[i].canonical, "\n");
  }
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) {
      if (Prefers(i, j)) absl::StrAppend(&canonical_form_, i, " > ", j, "\n");
    }
  }
  hash_ = StableHash(canonical_form_);
}

OutcomeSet PreferenceOrder::MostPreferred(OutcomeSet satisfied) const {
  OutcomeSet mp = 0;
  for (int i = 0; i < size(); ++i) {
    if (((satisfied >> i) & 1) != 0 && (satisfied & better_than_[i]) == 0) {
      mp |= OutcomeSet{1} << i;
    }
  }
  return mp;
}

Verdict PreferenceOrder::CompareMostPreferred(OutcomeSet a, OutcomeSet b) const {
  if (a == b) return Verdict::kIndifferent;
  if (a == 0 || b == 0) {
    if (completion_ != Completion::kMinimal) return Verdict::kIncomparable;
    return a == 0 ? Verdict::kWorse : Verdict::kBetter;
  }
  bool a_beats_some = false;  // some i in a, j in b with i P j
  bool b_beats_some = false;
  for (int i = 0; i < size(); ++i) {
    if (((a >> i) & 1) != 0 && (worse_than_[i] & b) != 0) a_beats_some = true;
    if (((b >> i) & 1) != 0 && (worse_than_[i] & a) != 0) b_beats_some = true;
  }
  if (a_beats_some && !b_beats_some) return Verdict::kBetter;
  if (b_beats_some && !a_beats_some) return Verdict::kWorse;
  return Verdict::kIncomparable;
}

Verdict PreferenceOrder::Compare(OutcomeSet a, OutcomeSet b) const {
  return CompareMostPreferred(MostPreferred(a), MostPreferred(b));
}

namespace {

class Builder {
 public:
  explicit Builder(const Specification& spec) : spec_(spec) {}

  absl::StatusOr<PreferenceOrder> Run() {
    const int n = static_cast<int>(spec_.outcomes.size());
    if (n == 0) return Error(0, "empty specification: no outcomes are declared");
    canonical_.resize(n);
    for (int i = 0; i < n; ++i) {
      if (absl::Status s = CheckFormula(i); !s.ok()) return s;
    }
    // Indifference classes: ~, and >= stated in both directions.
    parent_.resize(n);
    std::iota(parent_.begin(), parent_.end(), 0);
    for (const RelationDecl& r : spec_.relations) {
      if (r.relation == Relation::kIndifferent ||
          (r.relation == Relation::kWeak && HasWeak(r.right, r.left))) {
        parent_[Find(r.left)] = Find(r.right);
      }
    }
    std::vector<int>& class_of = class_of_;
    class_of.assign(n, -1);
    std::vector<std::vector<int>> members;
    for (int i = 0; i < n; ++i) {
      const int root = Find(i);
      if (class_of[root] < 0) {
        class_of[root] = static_cast<int>(members.size());
        members.emplace_back();
      }
      class_of[i] = class_of[root];
      members[class_of[i]].push_back(i);
    }
    const int k = static_cast<int>(members.size());
    if (k > kMaxOutcomes) {
      return Error(0,
                   absl::StrCat(k,
                                " distinct outcomes after merging indifferent ones; at "
                                "most ",
                                kMaxOutcomes, " are supported"));
    }
    // Direct strict edges between classes, with the relation that states each.
    direct_.assign(k, std::vector<int>(k, -1));
    for (size_t r = 0; r < spec_.relations.size(); ++r) {
      const RelationDecl& rel = spec_.relations[r];
      const int a = class_of[rel.left];
      const int b = class_of[rel.right];
      const bool strict =
          rel.relation == Relation::kStrict ||
          (rel.relation == Relation::kWeak && !HasWeak(rel.right, rel.left));
      if (rel.relation == Relation::kStrict && HasWeak(rel.right, rel.left)) {
        return Error(
            rel.position.offset,
            absl::StrCat(Name(rel.left), " > ", Name(rel.right), " (line ",
                         rel.position.line, ") contradicts ", Name(rel.right),
                         " >= ", Name(rel.left), " (line ", WeakLine(rel.right, rel.left),
                         "): strictly better cannot also be at least as good the "
                         "other way"));
      }
      if (!strict) continue;
      if (a == b) {
        return Error(rel.position.offset,
                     absl::StrCat(Name(rel.left), " ", RelationSymbol(rel.relation), " ",
                                  Name(rel.right), " (line ", rel.position.line,
                                  ") contradicts their indifference (",
                                  IndifferenceLines(rel.left, rel.right),
                                  "): indifferent outcomes cannot be strictly ordered"));
      }
      if (direct_[a][b] < 0) direct_[a][b] = static_cast<int>(r);
    }
    // Transitive closure (k <= 64: bit rows).
    std::vector<OutcomeSet> closure(k, 0);
    for (int a = 0; a < k; ++a) {
      for (int b = 0; b < k; ++b) {
        if (direct_[a][b] >= 0) closure[a] |= OutcomeSet{1} << b;
      }
    }
    for (int m = 0; m < k; ++m) {
      for (int a = 0; a < k; ++a) {
        if (((closure[a] >> m) & 1) != 0) closure[a] |= closure[m];
      }
    }
    for (int a = 0; a < k; ++a) {
      if (((closure[a] >> a) & 1) == 0) continue;
      const std::vector<int> cycle = Path(a, a);
      return Error(spec_.relations[cycle.front()].position.offset,
                   absl::StrCat("strict preference has a cycle: ", Chain(cycle),
                                "; strict preference must be a partial order"));
    }
    for (const RelationDecl& rel : spec_.relations) {
      if (rel.relation != Relation::kIncomparable) continue;
      const int a = class_of[rel.left];
      const int b = class_of[rel.right];
      if (a == b) {
        return Error(rel.position.offset,
                     absl::StrCat(Name(rel.left), " <> ", Name(rel.right), " (line ",
                                  rel.position.line, ") contradicts their indifference (",
                                  IndifferenceLines(rel.left, rel.right), ")"));
      }
      for (const auto& [x, y] : {std::pair{a, b}, std::pair{b, a}}) {
        if (((closure[x] >> y) & 1) == 0) continue;
        return Error(rel.position.offset,
                     absl::StrCat(Name(rel.left), " <> ", Name(rel.right), " (line ",
                                  rel.position.line, ") contradicts ", Chain(Path(x, y)),
                                  ", which makes them comparable"));
      }
    }
    return Finish(members, closure);
  }

 private:
  absl::Status Error(size_t offset, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(
        spec_.file, ":",
        logic::SourceErrorMessage(spec_.source, offset, 1, what, nullptr, nullptr)));
  }

  // "`a` > `b` > `c` (lines 4, 5)" for a chain of strict relations (a cycle ends where
  // it started).
  std::string Chain(const std::vector<int>& relations) const {
    std::vector<std::string> steps;
    std::vector<std::string> lines;
    for (int r : relations) {
      steps.push_back(Name(spec_.relations[r].left));
      lines.push_back(absl::StrCat(spec_.relations[r].position.line));
    }
    steps.push_back(Name(spec_.relations[relations.back()].right));
    return absl::StrCat(absl::StrJoin(steps, " > "), " (line",
                        lines.size() > 1 ? "s " : " ", absl::StrJoin(lines, ", "), ")");
  }

  std::string Name(int outcome) const {
    return absl::StrCat("`", QuoteExcerpt(spec_.outcomes[outcome].name), "`");
  }

  absl::Status CheckFormula(int i) {
    const OutcomeDecl& o = spec_.outcomes[i];
    logic::FormulaStore store;
    absl::StatusOr<logic::Formula> f = logic::ParseScLtl(o.formula, store);
    if (f.ok()) {
      canonical_[i] = store.CanonicalString(*f);
      return absl::OkStatus();
    }
    // Formulas occupy one line of the file: shift the formula's column.
    const std::optional<logic::FormulaError> e = logic::GetFormulaError(f.status());
    const size_t offset = o.formula_position.offset + (e.has_value() ? e->column - 1 : 0);
    const std::string what = absl::StrCat("in outcome `", o.name,
                                          "`: ", logic::ErrorWhat(f.status().message()));
    const std::string message = logic::SourceErrorMessage(
        spec_.source, offset, e.has_value() ? e->length : 1, what, nullptr, nullptr);
    return {f.status().code(), absl::StrCat(spec_.file, ":", message)};
  }

  int Find(int x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  bool HasWeak(int a, int b) const { return WeakLine(a, b) > 0; }
  int WeakLine(int a, int b) const {
    for (const RelationDecl& r : spec_.relations) {
      if (r.relation == Relation::kWeak && r.left == a && r.right == b)
        return r.position.line;
    }
    return 0;
  }
  // The lines of the ~ (or mutual >=) relations connecting a and b.
  std::string IndifferenceLines(int a, int b) const {
    std::vector<std::string> lines;
    for (const RelationDecl& r : spec_.relations) {
      const bool links = r.relation == Relation::kIndifferent ||
                         (r.relation == Relation::kWeak && HasWeak(r.right, r.left));
      if (links && ((r.left == a || r.right == a) || (r.left == b || r.right == b))) {
        lines.push_back(
            absl::StrCat(RelationSymbol(r.relation), " on line ", r.position.line));
      }
    }
    return absl::StrJoin(lines, ", ");
  }
  // Relations (indices) along a shortest chain of direct strict edges from class a to
  // class b (a == b: a cycle).
  std::vector<int> Path(int a, int b) const {
    const int k = static_cast<int>(direct_.size());
    std::vector<int> via(k, -2);
    std::deque<int> queue;
    for (int y = 0; y < k; ++y) {
      if (direct_[a][y] >= 0 && via[y] == -2) {
        via[y] = direct_[a][y];
        queue.push_back(y);
      }
    }
    while (!queue.empty() && via[b] == -2) {
      const int x = queue.front();
      queue.pop_front();
      for (int y = 0; y < k; ++y) {
        if (direct_[x][y] >= 0 && via[y] == -2) {
          via[y] = direct_[x][y];
          queue.push_back(y);
        }
      }
    }
    std::vector<int> path;
    for (int y = b; path.empty() || y != a;) {
      const int r = via[y];
      path.push_back(r);
      y = class_of_[spec_.relations[r].left];
      if (path.size() > direct_.size()) break;
    }
    std::reverse(path.begin(), path.end());
    return path;
  }
  absl::StatusOr<PreferenceOrder> Finish(const std::vector<std::vector<int>>& members,
                                         const std::vector<OutcomeSet>& closure) {
    const int k = static_cast<int>(members.size());
    std::vector<MergedOutcome> merged(k);
    for (int c = 0; c < k; ++c) {
      std::vector<std::string> formulas;
      std::vector<std::string> canon;
      for (int i : members[c]) {
        merged[c].names.push_back(spec_.outcomes[i].name);
        formulas.push_back(absl::StrCat("(", spec_.outcomes[i].formula, ")"));
        canon.push_back(canonical_[i]);
      }
      merged[c].formula = absl::StrJoin(formulas, " | ");
      std::sort(canon.begin(), canon.end());
      canon.erase(std::unique(canon.begin(), canon.end()), canon.end());
      merged[c].canonical = canon.size() == 1
                                ? canon[0]
                                : absl::StrCat("(", absl::StrJoin(canon, " | "), ")");
    }
    // Canonical order: by canonical formula.
    std::vector<int> order(k);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return merged[a].canonical < merged[b].canonical; });
    for (int i = 0; i + 1 < k; ++i) {
      const MergedOutcome& a = merged[order[i]];
      const MergedOutcome& b = merged[order[i + 1]];
      if (a.canonical == b.canonical) {
        const OutcomeDecl& second = spec_.outcomes[members[order[i + 1]][0]];
        return Error(
            second.position.offset,
            absl::StrCat("outcomes `", QuoteExcerpt(a.names[0]), "` and `", b.names[0],
                         "` have the same formula but are not indifferent; state `",
                         a.names[0], " ~ ", b.names[0], "` or remove one"));
      }
    }
    std::vector<int> rank(k);
    for (int i = 0; i < k; ++i) rank[order[i]] = i;
    PreferenceOrder::Parts parts;
    parts.completion = spec_.completion;
    parts.worse_than.assign(k, 0);
    for (int i = 0; i < k; ++i) parts.outcomes.push_back(merged[order[i]]);
    for (int a = 0; a < k; ++a) {
      for (int b = 0; b < k; ++b) {
        if (((closure[a] >> b) & 1) != 0)
          parts.worse_than[rank[a]] |= OutcomeSet{1} << rank[b];
      }
    }
    return PreferenceOrder(std::move(parts));
  }

  const Specification& spec_;
  std::vector<std::string> canonical_;
  std::vector<int> parent_;
  std::vector<int> class_of_;             // declared outcome -> merged class
  std::vector<std::vector<int>> direct_;  // direct_[a][b]: relation stating a > b, or -1
};

}  // namespace

absl::StatusOr<PreferenceOrder> BuildPreferenceOrder(const Specification& spec) {
  return Builder(spec).Run();
}

}  // namespace opportune::preferences
