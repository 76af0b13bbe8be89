// The parser's output: the formula as written, with source positions, before
// negations are pushed inward. Nodes live in one vector and refer to each other by
// index, so arbitrarily deep trees are freed without recursion.
#ifndef OPPORTUNE_CORE_LOGIC_SYNTAX_TREE_H_
#define OPPORTUNE_CORE_LOGIC_SYNTAX_TREE_H_

#include <cstdint>
#include <string>
#include <vector>

namespace opportune::logic {

enum class SyntaxOp : uint8_t {
  kTrue,
  kFalse,
  kProp,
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
};

struct SyntaxNode {
  SyntaxOp op;
  std::string name;  // proposition name (kProp)
  int left = -1;     // operand index (unary and binary operators)
  int right = -1;    // second operand index (binary operators)
  size_t begin = 0;  // byte span [begin, end) of the subformula in the source
  size_t end = 0;
};

struct SyntaxTree {
  std::string source;
  std::vector<SyntaxNode> nodes;
  int root = -1;
};

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_SYNTAX_TREE_H_
