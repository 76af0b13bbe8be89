// Exports of the preference automaton and its preference graph: DOT, JSON, summary.
//
// The automaton is shown over an explicit letter set (Expand): the full alphabet when
// |states| x 2^|AP| fits the expansion budget (2^27 transitions: e.g. 12 independent
// outcomes over 12 propositions), otherwise over the letters a model uses. Edges
// group the letters leading to one target into an irredundant guard.
#ifndef OPPORTUNE_CORE_PREFERENCES_PREFERENCE_EXPORT_H_
#define OPPORTUNE_CORE_PREFERENCES_PREFERENCE_EXPORT_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/preferences/preference_automaton.h"

namespace opportune::preferences {

// A specification as every export shows it (the CLI's `pref`, the service's
// ExportAutomaton and ValidateSpecification): a fresh copy of the automaton expanded
// over the full alphabet, so nodes are numbered in breadth-first order of discovery
// whatever sessions sharing the original explored, and its Moore minimization.
struct PreferenceView {
  std::shared_ptr<const PreferenceAutomaton> automaton;  // fresh, fully expanded
  ExplicitPreferenceDfa expanded;
  ExplicitPreferenceDfa minimized;
};

// RESOURCE_EXHAUSTED when the full alphabet or its expansion is too large (above
// max_transitions); such specifications still plan (the planner expands lazily over the
// letters a model uses).
absl::StatusOr<PreferenceView> ViewPreference(const PreferenceAutomaton& automaton,
                                              size_t max_transitions = size_t{1} << 25);

enum class PreferenceFormat { kSummary, kAutomatonDot, kGraphDot, kJson };
std::string Render(const PreferenceView& view, PreferenceFormat format);

// Every node's label, in the view's numbering.
std::vector<std::string> NodeLabels(const PreferenceView& view);

// "{B, E}" for a node's MP set, "nothing satisfied" for the bottom node.
std::string NodeLabel(const PreferenceOrder& order, const PreferenceNode& node);

// The preference graph: nodes as MP classes, an edge X2 -> X1 when X1 is better.
std::string PreferenceGraphDot(const PreferenceAutomaton& automaton);

// The expanded automaton: states labeled with their node.
std::string PreferenceDfaDot(const PreferenceAutomaton& automaton,
                             const ExplicitPreferenceDfa& dfa);

// Everything: outcomes, relation, hash, nodes, graph, the expanded automaton before
// minimization (sizes) and after (states and edges). Documented in docs/formats.md.
std::string PreferenceJson(const PreferenceAutomaton& automaton,
                           const ExplicitPreferenceDfa& expanded,
                           const ExplicitPreferenceDfa& minimized);

std::string PreferenceSummary(const PreferenceAutomaton& automaton,
                              const ExplicitPreferenceDfa& expanded,
                              const ExplicitPreferenceDfa& minimized);

}  // namespace opportune::preferences

#endif  // OPPORTUNE_CORE_PREFERENCES_PREFERENCE_EXPORT_H_
