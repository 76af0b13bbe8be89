#include "tools/opportune/robot_command.h"

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunAddRobot(const RemoteArgs& args) {
  return WithClient("robot add", args.connection, [&](client::Client& c) -> absl::Status {
    v1::CreateRobotRequest request;
    request.set_session_id(args.session);
    request.set_robot_id(args.robot);
    request.set_state(args.states.front());
    request.set_mode(ModeOf(args, v1::MODE_UNSPECIFIED));
    request.set_with_node_probabilities(args.probabilities);
    request.set_request_id(args.request_id);
    absl::StatusOr<v1::Robot> r = c.CreateRobot(request);
    if (!r.ok()) return r.status();
    std::cout << "robot " << r->robot_id() << " at " << r->decision().state()
              << " (seq 0; the next update is seq 1):\n";
    PrintDecision(r->decision());
    return absl::OkStatus();
  });
}

int RunListRobots(const RemoteArgs& args) {
  return WithClient(
      "robot list", args.connection, [&](client::Client& c) -> absl::Status {
        absl::StatusOr<std::vector<v1::Robot>> robots =
            c.ListRobots(args.session, args.page_size);
        if (!robots.ok()) return robots.status();
        for (const v1::Robot& r : *robots) {
          std::cout << r.robot_id() << "  seq " << r.seq() << "  at "
                    << r.decision().state() << "  " << RuleText(r.decision().rule())
                    << " " << r.decision().action() << "\n";
        }
        return absl::OkStatus();
      });
}

}  // namespace

std::vector<Subcommand> AddRobotCommands(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* robot = app.add_subcommand("robot", "Robots of a session");
  robot->require_subcommand(1);
  CLI::App* robot_add =
      robot->add_subcommand("add", "Add a robot at a state; prints its first action");
  robot_add->add_option("session", args->session, "Session id")->required();
  robot_add->add_option("--id", args->robot, "Robot id (default: chosen by the server)");
  robot_add->add_option(
      "--request-id", args->request_id,
      "Makes a retry safe: the same command again (same id, state and mode) answers "
      "the robot it created while it is at seq 0, instead of ROBOT_EXISTS; without "
      "--id the robot is named after it. 1 to 128 letters, digits, '-', '_', '.' "
      "(a UUID, say)");
  robot_add->add_option("--state", args->states, "Start state, e.g. x=2,y=1,battery=4")
      ->required()
      ->expected(1);
  robot_add->add_flag("--positive", args->positive, "Allow SPI when SASI is undefined");
  AddOpportunism(robot_add, *args);
  robot_add->add_flag("--probabilities", args->probabilities,
                      "With p*_W per node (the session must compute them)");

  CLI::App* robot_list = robot->add_subcommand(
      "list", "A session's robots by id: seq, state and last action of each");
  robot_list->add_option("session", args->session, "Session id")->required();
  AddPageSize(robot_list, *args);

  for (CLI::App* cmd : {robot_add, robot_list}) AddConnection(cmd, args->connection);
  return {{robot_add, [args] { return RunAddRobot(*args); }},
          {robot_list, [args] { return RunListRobots(*args); }}};
}

}  // namespace opportune::cli
