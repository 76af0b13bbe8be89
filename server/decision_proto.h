// The executor's decisions on the wire: names instead of indices (states by their
// variables, nodes by their MP classes), rules and modes as the proto's enums.
#ifndef OPPORTUNE_SERVER_DECISION_PROTO_H_
#define OPPORTUNE_SERVER_DECISION_PROTO_H_

#include <optional>

#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::server {

v1::Rule RuleToProto(planning::Rule rule);
planning::Rule RuleFromProto(v1::Rule rule);
// With p* when the plan has it, and p*_W for the improvement targets when asked
// (AddNodeProbabilities).
v1::Decision DecisionToProto(const planning::Plan& plan, const planning::Decision& d,
                             bool with_node_probabilities = false);
// Appends p*_W at d's state for each of d's improvement targets, in their order, when
// the plan has them (SolveOptions::node_probabilities).
void AddNodeProbabilities(const planning::Plan& plan, const planning::Decision& d,
                          v1::Decision* out);
// p* at product state v, or nothing when the plan was solved without it.
std::optional<v1::ProbabilityBounds> ImprovementProbabilityOf(const planning::Plan& plan,
                                                              planning::StateIndex v);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_DECISION_PROTO_H_
