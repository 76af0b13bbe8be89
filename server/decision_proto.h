// The executor's decisions on the wire: names instead of indices (states by their
// variables, nodes by their MP classes), rules and modes as the proto's enums.
#ifndef OPPORTUNE_SERVER_DECISION_PROTO_H_
#define OPPORTUNE_SERVER_DECISION_PROTO_H_

#include "core/planning/executor.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::server {

v1::Rule RuleToProto(planning::Rule rule);
planning::Rule RuleFromProto(v1::Rule rule);
v1::Decision DecisionToProto(const planning::Plan& plan, const planning::Decision& d);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_DECISION_PROTO_H_
