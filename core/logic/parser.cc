#include "core/logic/parser.h"

#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/logic/formula_error.h"
#include "core/util/bounded_text.h"

namespace opportune::logic {
namespace {

enum class Tok {
  kName,
  kTrue,
  kFalse,
  kNot,
  kAnd,
  kOr,
  kImplies,
  kEquiv,
  kNext,
  kEventually,
  kAlways,
  kUntil,
  kRelease,
  kLParen,
  kRParen,
  kEnd,
};

struct Token {
  Tok kind;
  size_t offset;
  size_t length;
  std::string name;  // kName: the proposition, without quotes
};

constexpr absl::string_view kExpectedFormula =
    "expected a formula (a proposition, true, false, `(`, `!`, `X`, `F` or `G`)";

bool IsNameStart(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
}
bool IsNameChar(char c) { return IsNameStart(c) || (c >= '0' && c <= '9'); }

std::string Describe(const Token& t, absl::string_view source) {
  if (t.kind == Tok::kEnd) return "end of input";
  return absl::StrCat("`", QuoteExcerpt(source.substr(t.offset, t.length)), "`");
}

class Lexer {
 public:
  explicit Lexer(absl::string_view source) : source_(source) {}

  absl::StatusOr<std::vector<Token>> Run() {
    std::vector<Token> tokens;
    size_t i = 0;
    while (true) {
      while (i < source_.size() && (source_[i] == ' ' || source_[i] == '\t' ||
                                    source_[i] == '\n' || source_[i] == '\r')) {
        ++i;
      }
      if (i == source_.size()) {
        tokens.push_back({Tok::kEnd, i, 0, ""});
        return tokens;
      }
      const char c = source_[i];
      auto symbol = [&](Tok kind, size_t length) {
        tokens.push_back({kind, i, length, ""});
        i += length;
      };
      auto starts = [&](absl::string_view s) { return source_.substr(i, s.size()) == s; };
      if (IsNameStart(c)) {
        size_t j = i;
        while (j < source_.size() && IsNameChar(source_[j])) ++j;
        const absl::string_view word = source_.substr(i, j - i);
        Tok kind = Tok::kName;
        if (word == "X") kind = Tok::kNext;
        if (word == "F") kind = Tok::kEventually;
        if (word == "G") kind = Tok::kAlways;
        if (word == "U") kind = Tok::kUntil;
        if (word == "R") kind = Tok::kRelease;
        if (word == "true") kind = Tok::kTrue;
        if (word == "false") kind = Tok::kFalse;
        tokens.push_back({kind, i, j - i, kind == Tok::kName ? std::string(word) : ""});
        i = j;
      } else if (c == '"') {
        const size_t close = source_.find('"', i + 1);
        const size_t newline = source_.find('\n', i + 1);
        if (close == absl::string_view::npos || newline < close) {
          return MakeFormulaError(
              FormulaErrorKind::kUnterminatedQuote, source_, i, 1,
              "unterminated quoted proposition: expected a closing `\"`");
        }
        if (close == i + 1) {
          return MakeFormulaError(FormulaErrorKind::kEmptyName, source_, i, 2,
                                  "empty proposition name `\"\"`");
        }
        tokens.push_back({Tok::kName, i, close + 1 - i,
                          std::string(source_.substr(i + 1, close - i - 1))});
        i = close + 1;
      } else if (c == '1' || c == '0') {
        if (i + 1 < source_.size() && IsNameChar(source_[i + 1])) {
          return MakeFormulaError(
              FormulaErrorKind::kUnexpectedCharacter, source_, i, 1,
              "a proposition cannot start with a digit (quote it: \"...\")");
        }
        symbol(c == '1' ? Tok::kTrue : Tok::kFalse, 1);
      } else if (starts("<->") || starts("<=>")) {
        symbol(Tok::kEquiv, 3);
      } else if (starts("->") || starts("=>")) {
        symbol(Tok::kImplies, 2);
      } else if (starts("&&") || starts("||")) {
        symbol(c == '&' ? Tok::kAnd : Tok::kOr, 2);
      } else if (c == '&') {
        symbol(Tok::kAnd, 1);
      } else if (c == '|') {
        symbol(Tok::kOr, 1);
      } else if (c == '!') {
        symbol(Tok::kNot, 1);
      } else if (c == '(') {
        symbol(Tok::kLParen, 1);
      } else if (c == ')') {
        symbol(Tok::kRParen, 1);
      } else {
        const bool printable = c >= 0x21 && c <= 0x7e;
        return MakeFormulaError(
            FormulaErrorKind::kUnexpectedCharacter, source_, i, 1,
            printable
                ? absl::StrCat("unexpected character `", absl::string_view(&c, 1), "`")
                : absl::StrCat(
                      "unexpected byte 0x",
                      absl::Hex(static_cast<unsigned char>(c), absl::kZeroPad2)));
      }
    }
  }

 private:
  absl::string_view source_;
};

class Parser {
 public:
  Parser(absl::string_view source, std::vector<Token> tokens)
      : source_(source), tokens_(std::move(tokens)) {}

  absl::StatusOr<SyntaxTree> Run() {
    if (Peek().kind == Tok::kEnd) {
      return MakeFormulaError(FormulaErrorKind::kEmpty, source_, 0, 1,
                              "empty formula: " + std::string(kExpectedFormula));
    }
    absl::StatusOr<int> root = Equiv();
    if (!root.ok()) return root.status();
    if (Peek().kind != Tok::kEnd) {
      const Token& t = Peek();
      if (t.kind == Tok::kRParen) {
        return MakeFormulaError(FormulaErrorKind::kUnexpectedToken, source_, t.offset, 1,
                                "unmatched `)`");
      }
      return MakeFormulaError(FormulaErrorKind::kUnexpectedToken, source_, t.offset,
                              t.length,
                              absl::StrCat("unexpected ", Describe(t, source_),
                                           ": expected an operator (&, |, ->, <->, U, R) "
                                           "or end of input"));
    }
    tree_.root = *root;
    tree_.source = std::string(source_);
    return std::move(tree_);
  }

 private:
  const Token& Peek() const { return tokens_[pos_]; }
  const Token& Take() { return tokens_[pos_++]; }

  int Add(SyntaxOp op, int left, int right, size_t begin, size_t end,
          std::string name = "") {
    tree_.nodes.push_back({op, std::move(name), left, right, begin, end});
    return static_cast<int>(tree_.nodes.size()) - 1;
  }
  int Binary(SyntaxOp op, int l, int r) {
    return Add(op, l, r, tree_.nodes[l].begin, tree_.nodes[r].end);
  }

  // Guards recursion depth; every recursive production enters through it.
  class Nesting {
   public:
    explicit Nesting(Parser& p) : p_(p) { ++p_.depth_; }
    ~Nesting() { --p_.depth_; }
    Nesting(const Nesting&) = delete;
    Nesting& operator=(const Nesting&) = delete;

   private:
    Parser& p_;
  };
  absl::Status CheckDepth() const {
    if (depth_ <= kMaxParseDepth) return absl::OkStatus();
    const Token& t = Peek();
    return MakeFormulaError(FormulaErrorKind::kNestingTooDeep, source_, t.offset,
                            t.length,
                            absl::StrCat("formula nested too deeply (parser depth limit ",
                                         kMaxParseDepth, ")"));
  }

  // Right-associative binary level: operand [op self].
  template <typename Operand>
  absl::StatusOr<int> RightAssoc(Operand operand, Tok tok, SyntaxOp op,
                                 absl::StatusOr<int> (Parser::*self)()) {
    Nesting nesting(*this);
    if (absl::Status s = CheckDepth(); !s.ok()) return s;
    absl::StatusOr<int> left = (this->*operand)();
    if (!left.ok()) return left;
    if (Peek().kind != tok) return left;
    Take();
    absl::StatusOr<int> right = (this->*self)();
    if (!right.ok()) return right;
    return Binary(op, *left, *right);
  }

  absl::StatusOr<int> Equiv() {
    return RightAssoc(&Parser::Implies, Tok::kEquiv, SyntaxOp::kEquiv, &Parser::Equiv);
  }
  absl::StatusOr<int> Implies() {
    return RightAssoc(&Parser::Or, Tok::kImplies, SyntaxOp::kImplies, &Parser::Implies);
  }
  absl::StatusOr<int> Until() {
    Nesting nesting(*this);
    if (absl::Status s = CheckDepth(); !s.ok()) return s;
    absl::StatusOr<int> left = Unary();
    if (!left.ok()) return left;
    const Tok k = Peek().kind;
    if (k != Tok::kUntil && k != Tok::kRelease) return left;
    Take();
    absl::StatusOr<int> right = Until();
    if (!right.ok()) return right;
    return Binary(k == Tok::kUntil ? SyntaxOp::kUntil : SyntaxOp::kRelease, *left,
                  *right);
  }

  // Associative levels: the operands of a chain are joined as a balanced tree, so that
  // a chain of thousands of conjuncts stays shallow for every later recursive pass.
  absl::StatusOr<int> Chain(Tok tok, SyntaxOp op,
                            absl::StatusOr<int> (Parser::*operand)()) {
    std::vector<int> items;
    absl::StatusOr<int> first = (this->*operand)();
    if (!first.ok()) return first;
    items.push_back(*first);
    while (Peek().kind == tok) {
      Take();
      absl::StatusOr<int> next = (this->*operand)();
      if (!next.ok()) return next;
      items.push_back(*next);
    }
    while (items.size() > 1) {
      std::vector<int> joined;
      for (size_t i = 0; i + 1 < items.size(); i += 2) {
        joined.push_back(Binary(op, items[i], items[i + 1]));
      }
      if (items.size() % 2 == 1) joined.push_back(items.back());
      items = std::move(joined);
    }
    return items[0];
  }
  absl::StatusOr<int> Or() { return Chain(Tok::kOr, SyntaxOp::kOr, &Parser::And); }
  absl::StatusOr<int> And() { return Chain(Tok::kAnd, SyntaxOp::kAnd, &Parser::Until); }

  absl::StatusOr<int> Unary() {
    Nesting nesting(*this);
    if (absl::Status s = CheckDepth(); !s.ok()) return s;
    const Token& t = Peek();
    SyntaxOp op;
    switch (t.kind) {
      case Tok::kNot:
        op = SyntaxOp::kNot;
        break;
      case Tok::kNext:
        op = SyntaxOp::kNext;
        break;
      case Tok::kEventually:
        op = SyntaxOp::kEventually;
        break;
      case Tok::kAlways:
        op = SyntaxOp::kAlways;
        break;
      default:
        return Atom();
    }
    const size_t begin = Take().offset;
    absl::StatusOr<int> operand = Unary();
    if (!operand.ok()) return operand;
    return Add(op, *operand, -1, begin, tree_.nodes[*operand].end);
  }

  absl::StatusOr<int> Atom() {
    const Token& t = Take();
    switch (t.kind) {
      case Tok::kTrue:
        return Add(SyntaxOp::kTrue, -1, -1, t.offset, t.offset + t.length);
      case Tok::kFalse:
        return Add(SyntaxOp::kFalse, -1, -1, t.offset, t.offset + t.length);
      case Tok::kName:
        return Add(SyntaxOp::kProp, -1, -1, t.offset, t.offset + t.length, t.name);
      case Tok::kLParen: {
        const size_t open = t.offset;
        absl::StatusOr<int> inner = Equiv();
        if (!inner.ok()) return inner;
        const Token& close = Peek();
        if (close.kind == Tok::kEnd) {
          return MakeFormulaError(FormulaErrorKind::kUnclosedParenthesis, source_, open,
                                  1,
                                  "this `(` is never closed: expected `)` before the end "
                                  "of input");
        }
        if (close.kind != Tok::kRParen) {
          return MakeFormulaError(
              FormulaErrorKind::kUnexpectedToken, source_, close.offset, close.length,
              absl::StrCat("unexpected ", Describe(close, source_),
                           ": expected an operator or `)` to close the `(` at column ",
                           ColumnOf(open)));
        }
        Take();
        // The parenthesized node keeps its own span; widen it to show the parentheses.
        tree_.nodes[*inner].begin = open;
        tree_.nodes[*inner].end = close.offset + 1;
        return *inner;
      }
      case Tok::kEnd:
        return MakeFormulaError(
            FormulaErrorKind::kUnexpectedEnd, source_, t.offset, 1,
            absl::StrCat("unexpected end of input: ", kExpectedFormula));
      default:
        return MakeFormulaError(
            FormulaErrorKind::kUnexpectedToken, source_, t.offset, t.length,
            absl::StrCat("unexpected ", Describe(t, source_), ": ", kExpectedFormula));
    }
  }

  size_t ColumnOf(size_t offset) const {
    const size_t nl =
        offset == 0 ? absl::string_view::npos : source_.rfind('\n', offset - 1);
    return nl == absl::string_view::npos ? offset + 1 : offset - nl;
  }

  absl::string_view source_;
  std::vector<Token> tokens_;
  size_t pos_ = 0;
  int depth_ = 0;
  SyntaxTree tree_;
};

}  // namespace

absl::StatusOr<SyntaxTree> ParseSyntaxTree(absl::string_view text) {
  absl::StatusOr<std::vector<Token>> tokens = Lexer(text).Run();
  if (!tokens.ok()) return tokens.status();
  return Parser(text, *std::move(tokens)).Run();
}

}  // namespace opportune::logic
