#include "tools/opportune/act_command.h"

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunAct(const RemoteArgs& args) {
  if (!args.robot.empty() && args.states.size() != 1) {
    return Fail("act", absl::InvalidArgumentError("a robot update has one --state"));
  }
  return WithClient("act", args.connection, [&](client::Client& c) -> absl::Status {
    for (const std::string& state : args.states) {
      v1::GetActionRequest request;
      request.set_session_id(args.session);
      request.set_robot_id(args.robot);
      request.set_seq(args.seq);
      request.set_state(state);
      request.set_action(args.action);
      request.set_resync(args.resync);
      request.set_mode(ModeOf(args, v1::MODE_UNSPECIFIED));
      request.set_with_node_probabilities(args.probabilities);
      absl::StatusOr<v1::ActionResponse> a = c.GetAction(request);
      if (!a.ok()) return a.status();
      std::cout << "at " << a->decision().state()
                << (args.robot.empty()
                        ? " (nothing satisfied yet)"
                        : absl::StrCat(" (robot ", args.robot, ", seq ", a->seq(),
                                       a->replayed() ? ", replayed" : "", ")"))
                << ":\n";
      PrintDecision(a->decision());
    }
    return absl::OkStatus();
  });
}

}  // namespace

Subcommand AddActCommand(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* act = app.add_subcommand(
      "act",
      "Ask a server for the action at a state: with --robot, report the robot's update\n"
      "number --seq (observed --state after --action); without, a fresh start at each "
      "--state.");
  act->add_option("session", args->session, "Session id")->required();
  act->add_option("--robot", args->robot, "Robot id");
  act->add_option("--seq", args->seq, "The update's sequence number (robot's seq + 1)");
  act->add_option("--state", args->states, "Observed state (repeatable without --robot)")
      ->required();
  act->add_option("--action", args->action, "The action the robot took");
  act->add_flag("--positive", args->positive, "Allow SPI (stateless answers only)");
  AddOpportunism(act, *args);
  act->add_flag("--probabilities", args->probabilities,
                "With p*_W per node (the session must compute them)");
  act->add_flag("--resync", args->resync,
                "The robot was moved: accept --state whatever the model says");

  AddConnection(act, args->connection);
  return {act, [args] { return RunAct(*args); }};
}

}  // namespace opportune::cli
