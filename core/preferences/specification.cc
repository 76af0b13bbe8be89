#include "core/preferences/specification.h"

#include <array>
#include <cctype>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/logic/formula_error.h"
#include "core/util/bounded_text.h"

namespace opportune::preferences {

absl::string_view RelationSymbol(Relation r) {
  switch (r) {
    case Relation::kStrict:
      return ">";
    case Relation::kWeak:
      return ">=";
    case Relation::kIndifferent:
      return "~";
    case Relation::kIncomparable:
      return "<>";
  }
  return "?";
}

absl::string_view CompletionName(Completion c) {
  switch (c) {
    case Completion::kMinimal:
      return "minimal";
    case Completion::kIncomparable:
      return "incomparable";
    case Completion::kNone:
      return "none";
  }
  return "?";
}

namespace {

// Names travel in every decision (node names); a long one is a mistake or an attack.
constexpr size_t kMaxOutcomeNameBytes = 128;

bool IsNameStart(char c) {
  return std::isalpha(static_cast<unsigned char>(c)) != 0 || c == '_';
}
bool IsNameChar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_';
}

// One line of the input, with the offset of its first byte in the whole text.
struct Line {
  absl::string_view text;  // without the comment and trailing white space
  size_t offset;
  int number;
};

// The lines of `text` with comments (`#` outside double quotes) removed.
std::vector<Line> Lines(absl::string_view text) {
  std::vector<Line> lines;
  size_t offset = 0;
  int number = 0;
  for (absl::string_view raw : absl::StrSplit(text, '\n')) {
    ++number;
    size_t end = raw.size();
    bool quoted = false;
    for (size_t i = 0; i < raw.size(); ++i) {
      if (raw[i] == '"') quoted = !quoted;
      if (raw[i] == '#' && !quoted) {
        end = i;
        break;
      }
    }
    absl::string_view content = raw.substr(0, end);
    while (!content.empty() && absl::ascii_isspace(content.back()))
      content.remove_suffix(1);
    if (!content.empty() && content.back() == '\r') content.remove_suffix(1);
    lines.push_back({content, offset, number});
    offset += raw.size() + 1;
  }
  return lines;
}

class Parser {
 public:
  Parser(absl::string_view text, absl::string_view file) : text_(text) {
    spec_.file = std::string(file);
    spec_.source = std::string(text);
  }

  absl::StatusOr<Specification> Run() {
    const std::vector<Line> lines = Lines(text_);
    const Line* first = nullptr;
    for (const Line& l : lines) {
      if (!Blank(l.text)) {
        first = &l;
        break;
      }
    }
    if (first == nullptr)
      return Error(0, 1, "empty specification: no outcomes are declared");
    absl::string_view head = absl::StripLeadingAsciiWhitespace(first->text);
    const bool exchange =
        absl::StartsWith(head, "prefscltl") || absl::StartsWith(head, "prefltlf");
    absl::Status s = exchange ? ExchangeFormat(lines) : OpportuneFormat(lines);
    if (!s.ok()) return s;
    if (spec_.outcomes.empty()) {
      return Error(0, 1, "empty specification: no outcomes are declared");
    }
    return std::move(spec_);
  }

 private:
  static bool Blank(absl::string_view s) { return absl::StripAsciiWhitespace(s).empty(); }

  absl::Status Error(size_t offset, size_t length, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(
        spec_.file, ":",
        logic::SourceErrorMessage(text_, offset, length, what, nullptr, nullptr)));
  }

  // Positions are asked for in increasing offsets, line after line: resuming from the
  // last one keeps a specification of many lines linear, not quadratic.
  SourcePosition PositionOf(size_t offset) const {
    offset = std::min(offset, text_.size());
    if (offset < cursor_.offset) cursor_ = SourcePosition{1, 1, 0};
    for (size_t i = cursor_.offset; i < offset; ++i) {
      if (text_[i] == '\n') {
        ++cursor_.line;
        cursor_.column = 1;
      } else {
        ++cursor_.column;
      }
    }
    cursor_.offset = offset;
    return cursor_;
  }

  // Offset of s (a view into text_) in text_.
  size_t OffsetOf(absl::string_view s) const {
    return static_cast<size_t>(s.data() - text_.data());
  }

  absl::Status AddOutcome(absl::string_view name, absl::string_view formula) {
    auto [it, inserted] =
        index_.try_emplace(std::string(name), static_cast<int>(spec_.outcomes.size()));
    if (!inserted) {
      const SourcePosition first = spec_.outcomes[it->second].position;
      return Error(OffsetOf(name), name.size(),
                   absl::StrCat("duplicate outcome `", name,
                                "`: already declared at line ", first.line));
    }
    spec_.outcomes.push_back({std::string(name), std::string(formula),
                              PositionOf(OffsetOf(name)), PositionOf(OffsetOf(formula))});
    return absl::OkStatus();
  }

  // outcome NAME = FORMULA | completion = VALUE | NAME OP NAME {OP NAME}
  absl::Status OpportuneFormat(const std::vector<Line>& lines) {
    struct PendingRelation {
      Relation relation;
      absl::string_view left;
      absl::string_view right;
      size_t op_offset;
    };
    std::vector<PendingRelation> pending;
    for (const Line& line : lines) {
      absl::string_view rest = absl::StripLeadingAsciiWhitespace(line.text);
      if (rest.empty()) continue;
      absl::string_view keyword = Word(rest);
      if (keyword == "outcome") {
        rest = absl::StripLeadingAsciiWhitespace(rest.substr(keyword.size()));
        absl::string_view name = Word(rest);
        if (name.empty()) {
          return Error(OffsetOf(rest), 1, "expected an outcome name after `outcome`");
        }
        if (name.size() > kMaxOutcomeNameBytes) {
          return Error(OffsetOf(name), name.size(),
                       absl::StrCat("the outcome name `", QuoteExcerpt(name), "` has ",
                                    name.size(), " characters; at most ",
                                    kMaxOutcomeNameBytes, " are allowed"));
        }
        rest = absl::StripLeadingAsciiWhitespace(rest.substr(name.size()));
        if (rest.empty() || (rest[0] != '=' && rest[0] != ':')) {
          return Error(rest.empty() ? OffsetOf(name) + name.size() : OffsetOf(rest), 1,
                       absl::StrCat("expected `=` and a formula after `outcome ",
                                    QuoteExcerpt(name), "`"));
        }
        absl::string_view formula = absl::StripLeadingAsciiWhitespace(rest.substr(1));
        if (formula.empty()) {
          return Error(OffsetOf(rest), 1,
                       absl::StrCat("outcome `", QuoteExcerpt(name),
                                    "` has no formula after `=`"));
        }
        if (absl::Status s = AddOutcome(name, formula); !s.ok()) return s;
        continue;
      }
      if (keyword == "completion") {
        rest = absl::StripLeadingAsciiWhitespace(rest.substr(keyword.size()));
        if (!rest.empty() && (rest[0] == '=' || rest[0] == ':')) {
          rest = absl::StripLeadingAsciiWhitespace(rest.substr(1));
        }
        if (rest == "minimal") {
          spec_.completion = Completion::kMinimal;
        } else if (rest == "incomparable") {
          spec_.completion = Completion::kIncomparable;
        } else if (rest == "none") {
          spec_.completion = Completion::kNone;
        } else {
          return Error(
              OffsetOf(rest), rest.size(),
              "expected `minimal`, `incomparable` or `none` after `completion =`");
        }
        continue;
      }
      // A relation chain.
      absl::string_view left = Word(rest);
      if (left.empty()) {
        return Error(
            OffsetOf(rest), 1,
            "expected `outcome NAME = FORMULA`, `completion = ...` or a relation "
            "such as `B > A`");
      }
      rest = absl::StripLeadingAsciiWhitespace(rest.substr(left.size()));
      if (rest.empty()) {
        return Error(OffsetOf(left) + left.size(), 1,
                     absl::StrCat("expected a relation (>, >=, ~, <> or ||) after `",
                                  QuoteExcerpt(left), "`"));
      }
      while (!rest.empty()) {
        Relation relation;
        size_t op_length = 0;
        if (absl::StartsWith(rest, ">=")) {
          relation = Relation::kWeak;
          op_length = 2;
        } else if (absl::StartsWith(rest, "<>") || absl::StartsWith(rest, "||")) {
          relation = Relation::kIncomparable;
          op_length = 2;
        } else if (rest[0] == '>') {
          relation = Relation::kStrict;
          op_length = 1;
        } else if (rest[0] == '~') {
          relation = Relation::kIndifferent;
          op_length = 1;
        } else {
          return Error(
              OffsetOf(rest), 1,
              absl::StrCat("expected a relation (>, >=, ~, <> or ||) instead of `",
                           QuoteExcerpt(rest.substr(0, 1)), "`"));
        }
        const size_t op_offset = OffsetOf(rest);
        rest = absl::StripLeadingAsciiWhitespace(rest.substr(op_length));
        absl::string_view right = Word(rest);
        if (right.empty()) {
          return Error(rest.empty() ? op_offset + op_length : OffsetOf(rest), 1,
                       absl::StrCat("expected an outcome name after `",
                                    RelationSymbol(relation), "`"));
        }
        pending.push_back({relation, left, right, op_offset});
        left = right;
        rest = absl::StripLeadingAsciiWhitespace(rest.substr(right.size()));
      }
    }
    for (const PendingRelation& r : pending) {
      absl::StatusOr<int> a = Resolve(r.left);
      if (!a.ok()) return a.status();
      absl::StatusOr<int> b = Resolve(r.right);
      if (!b.ok()) return b.status();
      if (*a == *b) {
        return Error(
            OffsetOf(r.left), OffsetOf(r.right) + r.right.size() - OffsetOf(r.left),
            absl::StrCat("outcome `", QuoteExcerpt(r.left), "` is related to itself"));
      }
      spec_.relations.push_back({r.relation, *a, *b, PositionOf(r.op_offset)});
    }
    return absl::OkStatus();
  }

  absl::StatusOr<int> Resolve(absl::string_view name) const {
    auto it = index_.find(std::string(name));
    if (it == index_.end()) {
      return Error(OffsetOf(name), name.size(),
                   absl::StrCat("unknown outcome `", QuoteExcerpt(name),
                                "` (declare it with `outcome ", QuoteExcerpt(name),
                                " = FORMULA`)"));
    }
    return it->second;
  }

  static absl::string_view Word(absl::string_view s) {
    if (s.empty() || !IsNameStart(s[0])) return s.substr(0, 0);
    size_t n = 1;
    while (n < s.size() && IsNameChar(s[n])) ++n;
    return s.substr(0, n);
  }

  // prefscltl N, N formulas, then "op, i, j" lines.
  absl::Status ExchangeFormat(const std::vector<Line>& lines) {
    size_t i = 0;
    while (Blank(lines[i].text)) ++i;
    absl::string_view head = absl::StripAsciiWhitespace(lines[i].text);
    const absl::string_view keyword = Word(head);
    absl::string_view count_text =
        absl::StripAsciiWhitespace(head.substr(keyword.size()));
    int count = 0;
    if (!absl::SimpleAtoi(count_text, &count) || count <= 0) {
      return Error(
          count_text.empty() ? OffsetOf(head) + keyword.size() : OffsetOf(count_text),
          std::max<size_t>(1, count_text.size()),
          absl::StrCat("expected the number of formulas after `", QuoteExcerpt(keyword),
                       "`"));
    }
    ++i;
    for (int k = 0; k < count; ++i) {
      if (i >= lines.size()) {
        return Error(text_.size(), 1,
                     absl::StrCat("the header announces ", count, " formulas but only ",
                                  k, " follow"));
      }
      absl::string_view formula = absl::StripAsciiWhitespace(lines[i].text);
      if (formula.empty()) continue;
      const std::string name = absl::StrCat("phi", k);
      // Names point at the formula, the only text an exchange-format outcome has.
      auto [it, inserted] =
          index_.try_emplace(name, static_cast<int>(spec_.outcomes.size()));
      (void)it;
      (void)inserted;
      spec_.outcomes.push_back({name, std::string(formula), PositionOf(OffsetOf(formula)),
                                PositionOf(OffsetOf(formula))});
      ++k;
    }
    for (; i < lines.size(); ++i) {
      absl::string_view line = absl::StripAsciiWhitespace(lines[i].text);
      if (line.empty()) continue;
      std::vector<absl::string_view> fields = absl::StrSplit(line, ',');
      if (fields.size() != 3) {
        return Error(
            OffsetOf(line), line.size(),
            absl::StrCat("expected `op, i, j` (op one of >, >=, ~, <>) but found ",
                         fields.size(), " field", fields.size() == 1 ? "" : "s",
                         fields.size() == 1
                             ? " (more formula lines than the header announces?)"
                             : ""));
      }
      for (absl::string_view& f : fields) f = absl::StripAsciiWhitespace(f);
      Relation relation;
      if (fields[0] == ">") {
        relation = Relation::kStrict;
      } else if (fields[0] == ">=") {
        relation = Relation::kWeak;
      } else if (fields[0] == "~") {
        relation = Relation::kIndifferent;
      } else if (fields[0] == "<>") {
        relation = Relation::kIncomparable;
      } else {
        return Error(OffsetOf(fields[0]), std::max<size_t>(1, fields[0].size()),
                     absl::StrCat("unknown relation `", QuoteExcerpt(fields[0]),
                                  "` (expected >, >=, ~ or <>)"));
      }
      std::array<int, 2> ends{};
      for (int e = 0; e < 2; ++e) {
        absl::string_view f = fields[1 + e];
        if (!absl::SimpleAtoi(f, &ends[e]) || ends[e] < 0 || ends[e] >= count) {
          return Error(OffsetOf(f), std::max<size_t>(1, f.size()),
                       absl::StrCat("expected a formula index from 0 to ", count - 1,
                                    " instead of `", QuoteExcerpt(f), "`"));
        }
      }
      if (ends[0] == ends[1]) {
        return Error(OffsetOf(fields[1]), 1,
                     absl::StrCat("formula ", ends[0], " is related to itself"));
      }
      spec_.relations.push_back(
          {relation, ends[0], ends[1], PositionOf(OffsetOf(fields[0]))});
    }
    return absl::OkStatus();
  }

  absl::string_view text_;
  Specification spec_;
  mutable SourcePosition cursor_{1, 1, 0};
  absl::flat_hash_map<std::string, int> index_;
};

}  // namespace

absl::StatusOr<Specification> ParseSpecification(absl::string_view text,
                                                 absl::string_view file) {
  return Parser(text, file).Run();
}

}  // namespace opportune::preferences
