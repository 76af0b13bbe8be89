// A complete deterministic finite automaton over 2^AP with symbolic guards.
//
// Immutable once built and safe to share between threads (hand it around as
// std::shared_ptr<const Dfa>). Edges are stored as compressed rows: the edges of state q
// are edges()[edge_begin[q] .. edge_begin[q+1]), one per target, each with a guard: a
// run of cubes (an irredundant cover: the cubes of one edge may overlap). The guards of
// one state are disjoint and cover the alphabet.
#ifndef OPPORTUNE_CORE_AUTOMATA_DFA_H_
#define OPPORTUNE_CORE_AUTOMATA_DFA_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/types/span.h"
#include "core/automata/label.h"

namespace opportune::automata {

using StateId = uint32_t;

struct DfaEdge {
  StateId target;
  uint32_t cube_begin;  // into Dfa::cubes()
  uint32_t cube_end;
};

class Dfa {
 public:
  struct Parts {
    std::string formula;  // the formula it recognizes, in NNF, for display
    std::vector<std::string> propositions;
    StateId initial = 0;
    std::vector<bool> accepting;
    std::vector<uint32_t> edge_begin;  // size num_states + 1
    std::vector<DfaEdge> edges;
    std::vector<Cube> cubes;
  };
  explicit Dfa(Parts parts) : p_(std::move(parts)) {}

  int num_states() const { return static_cast<int>(p_.accepting.size()); }
  size_t num_edges() const { return p_.edges.size(); }
  size_t num_cubes() const { return p_.cubes.size(); }
  StateId initial() const { return p_.initial; }
  bool IsAccepting(StateId q) const { return p_.accepting[q]; }
  const std::vector<std::string>& propositions() const { return p_.propositions; }
  const std::string& formula() const { return p_.formula; }

  absl::Span<const DfaEdge> Edges(StateId q) const {
    return absl::MakeConstSpan(p_.edges.data() + p_.edge_begin[q],
                               p_.edges.data() + p_.edge_begin[q + 1]);
  }
  absl::Span<const Cube> Guard(const DfaEdge& e) const {
    return absl::MakeConstSpan(p_.cubes.data() + e.cube_begin,
                               p_.cubes.data() + e.cube_end);
  }
  std::string GuardText(const DfaEdge& e) const {
    return GuardToString(p_.cubes.data() + e.cube_begin, p_.cubes.data() + e.cube_end,
                         p_.propositions);
  }

  // The successor of q on `label` by scanning q's guards (bits of propositions the
  // automaton does not know are ignored). For repeated stepping use DfaStepper, which
  // makes this O(1).
  StateId Successor(StateId q, Label label) const;

  // The successor of every state on one label: one pass over all cubes.
  std::vector<StateId> Column(Label label) const;

  // Bit set of the named true propositions; names the automaton does not use are
  // irrelevant to it and ignored.
  Label LabelOf(absl::Span<const std::string> true_propositions) const;

  // Bits of the automaton's propositions.
  Label PropositionMask() const {
    const size_t n = p_.propositions.size();
    return n >= 64 ? ~Label{0} : (Label{1} << n) - 1;
  }

 private:
  Parts p_;
};

}  // namespace opportune::automata

#endif  // OPPORTUNE_CORE_AUTOMATA_DFA_H_
