#include "core/logic/formula.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"

namespace opportune::logic {
namespace {

constexpr uint32_t kNoOperand = 0xFFFFFFFFu;

uint32_t IdOf(Formula f) { return f == nullptr ? kNoOperand : f->id(); }

bool IsLiteral(Formula f) { return f->op() == Op::kProp || f->op() == Op::kNotProp; }

}  // namespace

FormulaStore::FormulaStore() {
  false_ = Intern(Op::kFalse, -1, nullptr, nullptr);
  true_ = Intern(Op::kTrue, -1, nullptr, nullptr);
}

Formula FormulaStore::Intern(Op op, int prop, Formula left, Formula right) {
  const Key key{op, prop, IdOf(left), IdOf(right)};
  auto it = unique_.find(key);
  if (it != unique_.end()) return it->second;
  nodes_.push_back(
      FormulaNode(op, prop, left, right, static_cast<uint32_t>(nodes_.size())));
  Formula f = &nodes_.back();
  unique_.emplace(key, f);
  return f;
}

int FormulaStore::InternProposition(absl::string_view name) {
  auto [it, inserted] = proposition_index_.try_emplace(
      std::string(name), static_cast<int>(propositions_.size()));
  if (inserted) propositions_.emplace_back(name);
  return it->second;
}

Formula FormulaStore::Prop(int prop) { return Intern(Op::kProp, prop, nullptr, nullptr); }
Formula FormulaStore::NotProp(int prop) {
  return Intern(Op::kNotProp, prop, nullptr, nullptr);
}

Formula FormulaStore::And(Formula a, Formula b) { return Junction(Op::kAnd, a, b); }
Formula FormulaStore::Or(Formula a, Formula b) { return Junction(Op::kOr, a, b); }

// & and | are hash-consed modulo associativity, commutativity and idempotence: the
// operands of nested chains are gathered, sorted by id, deduplicated and rebuilt as one
// right-leaning chain, so a & (b & c), (c & b) & a and a & b & c & a are one node.
Formula FormulaStore::Junction(Op op, Formula a, Formula b) {
  const bool conj = op == Op::kAnd;
  Formula absorbing = conj ? false_ : true_;  // x & false = false, x | true = true
  Formula neutral = conj ? true_ : false_;
  if (a == absorbing || b == absorbing) return absorbing;
  if (a == neutral) return b;
  if (b == neutral || a == b) return a;
  std::vector<Formula> operands;
  for (Formula side : {a, b}) {
    Formula f = side;
    while (f->op() == op) {
      operands.push_back(f->left());
      f = f->right();
    }
    operands.push_back(f);
  }
  std::sort(operands.begin(), operands.end(),
            [](Formula x, Formula y) { return x->id() < y->id(); });
  operands.erase(std::unique(operands.begin(), operands.end()), operands.end());
  // p & !p = false, p | !p = true. Literals of one proposition sort next to each other
  // only by accident, so look them up.
  absl::flat_hash_map<int, Op> literal_polarity;
  for (Formula f : operands) {
    if (!IsLiteral(f)) continue;
    auto [it, inserted] = literal_polarity.try_emplace(f->prop(), f->op());
    if (!inserted && it->second != f->op()) return absorbing;
  }
  Formula chain = operands.back();
  for (size_t i = operands.size() - 1; i-- > 0;)
    chain = Intern(op, -1, operands[i], chain);
  return chain;
}

Formula FormulaStore::Next(Formula a) {
  if (a == true_ || a == false_) return a;  // on infinite words X true = true
  return Intern(Op::kNext, -1, a, nullptr);
}

Formula FormulaStore::Eventually(Formula a) {
  if (a == true_ || a == false_) return a;
  if (a->op() == Op::kEventually) return a;  // F F a = F a
  return Intern(Op::kEventually, -1, a, nullptr);
}

Formula FormulaStore::Always(Formula a) {
  if (a == true_ || a == false_) return a;
  if (a->op() == Op::kAlways) return a;  // G G a = G a
  return Intern(Op::kAlways, -1, a, nullptr);
}

Formula FormulaStore::Until(Formula a, Formula b) {
  if (b == true_ || b == false_) return b;  // a U true = true, a U false = false
  if (a == false_ || a == b) return b;      // false U b = b, b U b = b
  if (a == true_) return Eventually(b);
  return Intern(Op::kUntil, -1, a, b);
}

Formula FormulaStore::Release(Formula a, Formula b) {
  if (b == true_ || b == false_) return b;  // a R true = true, a R false = false
  if (a == true_ || a == b) return b;       // true R b = b, b R b = b
  if (a == false_) return Always(b);
  return Intern(Op::kRelease, -1, a, b);
}

bool IsPropositional(Formula f) {
  switch (f->op()) {
    case Op::kFalse:
    case Op::kTrue:
    case Op::kProp:
    case Op::kNotProp:
      return true;
    case Op::kAnd:
    case Op::kOr:
      return IsPropositional(f->left()) && IsPropositional(f->right());
    default:
      return false;
  }
}

namespace {

// Binding strength in the parser's grammar; higher binds tighter.
int Precedence(Op op) {
  switch (op) {
    case Op::kOr:
      return 1;
    case Op::kAnd:
      return 2;
    case Op::kUntil:
    case Op::kRelease:
      return 3;
    case Op::kNext:
    case Op::kEventually:
    case Op::kAlways:
    case Op::kNotProp:
      return 4;
    default:
      return 5;
  }
}

bool IsPlainIdentifier(absl::string_view name) {
  if (name.empty()) return false;
  if (name == "X" || name == "F" || name == "G" || name == "U" || name == "R" ||
      name == "true" || name == "false") {
    return false;
  }
  for (size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    const bool digit = c >= '0' && c <= '9';
    if (!(alpha || (i > 0 && digit))) return false;
  }
  return true;
}

void Print(const FormulaStore& store, Formula f, std::string& out) {
  auto name = [&](int prop) {
    const std::string& n = store.propositions()[prop];
    return IsPlainIdentifier(n) ? n : absl::StrCat("\"", n, "\"");
  };
  // Prints an operand, parenthesized when it binds looser than its context requires.
  auto operand = [&](Formula g, int min_precedence) {
    const bool parens = Precedence(g->op()) < min_precedence;
    if (parens) out += '(';
    Print(store, g, out);
    if (parens) out += ')';
  };
  const int p = Precedence(f->op());
  switch (f->op()) {
    case Op::kFalse:
      out += "false";
      return;
    case Op::kTrue:
      out += "true";
      return;
    case Op::kProp:
      out += name(f->prop());
      return;
    case Op::kNotProp:
      absl::StrAppend(&out, "!", name(f->prop()));
      return;
    case Op::kAnd:
    case Op::kOr:
      operand(f->left(), p);
      out += f->op() == Op::kAnd ? " & " : " | ";
      operand(f->right(), p);
      return;
    case Op::kUntil:
    case Op::kRelease:
      // Right-associative: the left operand needs parentheses at equal precedence.
      operand(f->left(), p + 1);
      out += f->op() == Op::kUntil ? " U " : " R ";
      operand(f->right(), p);
      return;
    case Op::kNext:
    case Op::kEventually:
    case Op::kAlways:
      out += f->op() == Op::kNext ? "X " : f->op() == Op::kEventually ? "F " : "G ";
      operand(f->left(), p);
      return;
  }
}

}  // namespace

std::string FormulaStore::ToString(Formula f) const {
  std::string out;
  Print(*this, f, out);
  return out;
}

std::string FormulaStore::CanonicalString(Formula f) const {
  switch (f->op()) {
    case Op::kAnd:
    case Op::kOr: {
      std::vector<std::string> parts;
      Formula g = f;
      while (g->op() == f->op()) {
        parts.push_back(CanonicalString(g->left()));
        g = g->right();
      }
      parts.push_back(CanonicalString(g));
      std::sort(parts.begin(), parts.end());
      std::string out = "(";
      for (size_t i = 0; i < parts.size(); ++i) {
        if (i > 0) out += f->op() == Op::kAnd ? " & " : " | ";
        out += parts[i];
      }
      return out + ")";
    }
    case Op::kNext:
    case Op::kEventually:
    case Op::kAlways:
      return absl::StrCat(f->op() == Op::kNext         ? "X "
                          : f->op() == Op::kEventually ? "F "
                                                       : "G ",
                          "(", CanonicalString(f->left()), ")");
    case Op::kUntil:
    case Op::kRelease:
      return absl::StrCat("(", CanonicalString(f->left()),
                          f->op() == Op::kUntil ? ") U (" : ") R (",
                          CanonicalString(f->right()), ")");
    default:
      return ToString(f);
  }
}

}  // namespace opportune::logic
