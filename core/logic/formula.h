// Hash-consed scLTL formulas in negation normal form.
//
// A FormulaStore owns every node it creates and interns them, so structurally equal
// formulas (after the simplifications below) are one node and compare by pointer.
// Nodes are immutable; a store is thread-compatible (use one per thread, or guard it).
#ifndef OPPORTUNE_CORE_LOGIC_FORMULA_H_
#define OPPORTUNE_CORE_LOGIC_FORMULA_H_

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/string_view.h"

namespace opportune::logic {

// Labels are 64-bit proposition sets, so one formula may use at most 64 propositions.
inline constexpr int kMaxPropositions = 64;

// Operators of the NNF. Negation only occurs on propositions (kNotProp). kAlways and
// kRelease exist so that the co-safety check can name them; scLTL rejects them.
enum class Op : uint8_t {
  kFalse,
  kTrue,
  kProp,
  kNotProp,
  kAnd,
  kOr,
  kNext,
  kEventually,
  kAlways,
  kUntil,
  kRelease,
};

class FormulaNode {
 public:
  Op op() const { return op_; }
  // Index of the proposition in the owning store (kProp, kNotProp only).
  int prop() const { return prop_; }
  // Operands: `left` for unary operators, both for binary ones.
  const FormulaNode* left() const { return left_; }
  const FormulaNode* right() const { return right_; }
  // Creation index in the owning store: stable, dense, usable as a vector index.
  uint32_t id() const { return id_; }

 private:
  friend class FormulaStore;
  FormulaNode(Op op, int prop, const FormulaNode* left, const FormulaNode* right,
              uint32_t id)
      : op_(op), prop_(prop), left_(left), right_(right), id_(id) {}
  Op op_;
  int prop_;
  const FormulaNode* left_;
  const FormulaNode* right_;
  uint32_t id_;
};

using Formula = const FormulaNode*;

class FormulaStore {
 public:
  FormulaStore();
  FormulaStore(const FormulaStore&) = delete;
  FormulaStore& operator=(const FormulaStore&) = delete;

  // The constructors simplify as they intern: constants are folded (X true = true,
  // a U false = false, true U b = F b, false R b = G b, ...), idempotence (a & a = a,
  // F F a = F a) and complementary literals (p & !p = false). Every rule is an LTL
  // equivalence on infinite words. & and | are kept as sorted, duplicate-free chains,
  // so equal conjunctions (disjunctions) are one node however they were written.
  Formula True() const { return true_; }
  Formula False() const { return false_; }
  Formula Prop(int prop);
  Formula NotProp(int prop);
  Formula And(Formula a, Formula b);
  Formula Or(Formula a, Formula b);
  Formula Next(Formula a);
  Formula Eventually(Formula a);
  Formula Always(Formula a);
  Formula Until(Formula a, Formula b);
  Formula Release(Formula a, Formula b);

  // Registers a proposition name (idempotent) and returns its index; indices follow
  // the order of first registration.
  int InternProposition(absl::string_view name);
  const std::vector<std::string>& propositions() const { return propositions_; }

  // Prints `f` in the parser's syntax with minimal parentheses; the result parses
  // back to the same node.
  std::string ToString(Formula f) const;

  // Like ToString, but independent of the order in which nodes were created: the
  // operands of & and | chains are sorted by their canonical text, and propositions are
  // printed by name. Equal formulas written differently (F b & F a, F a & F b) print
  // the same; used for canonical forms and content hashes.
  std::string CanonicalString(Formula f) const;

  size_t size() const { return nodes_.size(); }

 private:
  struct Key {
    Op op;
    int prop;
    uint32_t left;
    uint32_t right;
    bool operator==(const Key&) const = default;
    template <typename H>
    friend H AbslHashValue(H h, const Key& k) {
      return H::combine(std::move(h), k.op, k.prop, k.left, k.right);
    }
  };
  Formula Intern(Op op, int prop, Formula left, Formula right);
  Formula Junction(Op op, Formula a, Formula b);

  std::deque<FormulaNode> nodes_;
  absl::flat_hash_map<Key, Formula> unique_;
  Formula true_;
  Formula false_;
  std::vector<std::string> propositions_;
  absl::flat_hash_map<std::string, int> proposition_index_;
};

// True for the operators that have no temporal content (constants, literals, & and |
// over such formulas).
bool IsPropositional(Formula f);

}  // namespace opportune::logic

#endif  // OPPORTUNE_CORE_LOGIC_FORMULA_H_
