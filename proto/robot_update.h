// A stream's robot update as the unary request it stands for: streams and GetAction
// share one decision path, and load generators build requests the same way.
#ifndef OPPORTUNE_PROTO_ROBOT_UPDATE_H_
#define OPPORTUNE_PROTO_ROBOT_UPDATE_H_

#include "opportune/v1/opportune.pb.h"

namespace opportune::rpc {

inline opportune::v1::GetActionRequest ActionRequestOf(
    const opportune::v1::RobotUpdate& update) {
  opportune::v1::GetActionRequest request;
  request.set_session_id(update.session_id());
  request.set_robot_id(update.robot_id());
  request.set_seq(update.seq());
  request.set_state(update.state());
  request.set_action(update.action());
  request.set_resync(update.resync());
  request.set_with_node_probabilities(update.with_node_probabilities());
  return request;
}

}  // namespace opportune::rpc

#endif  // OPPORTUNE_PROTO_ROBOT_UPDATE_H_
