// Exports of the preference automaton and its preference graph: DOT, JSON, summary.
//
// The automaton is shown over an explicit letter set (Expand): the full alphabet when
// |states| x 2^|AP| fits the expansion budget (2^27 transitions: e.g. 12 independent
// outcomes over 12 propositions), otherwise over the letters a model uses. Edges
// group the letters leading to one target into an irredundant guard.
#ifndef OPPORTUNE_CORE_PREFERENCES_PREFERENCE_EXPORT_H_
#define OPPORTUNE_CORE_PREFERENCES_PREFERENCE_EXPORT_H_

#include <string>

#include "core/preferences/preference_automaton.h"

namespace opportune::preferences {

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
