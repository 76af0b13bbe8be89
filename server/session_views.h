// How the service shows what it holds: a solved session's summary, and a robot.
#ifndef OPPORTUNE_SERVER_SESSION_VIEWS_H_
#define OPPORTUNE_SERVER_SESSION_VIEWS_H_

#include <cstdint>
#include <string>

#include "core/planning/executor.h"
#include "opportune/v1/opportune.pb.h"
#include "server/plan_solver.h"

namespace opportune::server {

// The solved part of a session's summary: sizes, nodes and their order, what each
// initial state secures and does first (in `mode`), the caches hit, the phases' times.
v1::Session SummarizeSolved(const SolvedPlan& solved, planning::Mode mode);

// A robot as CreateRobot and GetRobot answer it.
v1::Robot RobotProto(const std::string& session_id, const std::string& robot_id,
                     uint64_t seq, int mode, const v1::Decision& decision);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SESSION_VIEWS_H_
