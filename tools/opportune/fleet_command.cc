#include "tools/opportune/fleet_command.h"

#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/mdp/model_files.h"
#include "core/mdp/sampling.h"
#include "proto/status_details.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunFleet(const RemoteArgs& args) {
  return WithClient("fleet", args.connection, [&](client::Client& c) -> absl::Status {
    mdp::ModelFiles files{args.files.model, args.files.lab, args.files.sta};
    absl::StatusOr<mdp::Mdp> model = mdp::LoadModelFiles(files);
    if (!model.ok()) return model.status();
    const mdp::Mdp& m = *model;
    absl::StatusOr<mdp::StateIndex> start = mdp::ParseState(m, args.states.front());
    if (!start.ok()) return start.status();

    struct Robot {
      std::string id;
      mdp::StateIndex state;
      v1::Decision decision;
      int improvements = 0;
    };
    std::vector<Robot> robots;
    for (int i = 0; i < args.robots; ++i) {
      v1::CreateRobotRequest request;
      request.set_session_id(args.session);
      request.set_robot_id(absl::StrCat("fleet-", args.seed, "-", i));
      request.set_state(args.states.front());
      absl::StatusOr<v1::Robot> r = c.CreateRobot(request);
      if (!r.ok()) return r.status();
      robots.push_back({r->robot_id(), *start, r->decision(), 0});
    }
    std::mt19937_64 rng(args.seed);
    std::unique_ptr<client::ActionStream> stream = c.OpenActionStream(args.session);
    for (int step = 1; step <= args.steps; ++step) {
      // Move every robot by the model, then send the fleet's observations at once.
      for (Robot& r : robots) {
        const mdp::ChoiceIndex choice = mdp::ChoiceNamed(m, r.state, r.decision.action());
        const mdp::StateIndex next = m.successor(mdp::SampleTransition(m, choice, rng));
        v1::RobotUpdate update;
        update.set_session_id(args.session);
        update.set_robot_id(r.id);
        update.set_seq(uint64_t(step));
        update.set_state(m.StateName(next));
        update.set_action(m.action(choice));
        if (!stream->Send(update)) break;
        r.state = next;
      }
      for (Robot& r : robots) {
        v1::StreamActionsResponse response;
        if (!stream->Read(response)) {
          absl::Status end = stream->Finish();
          return end.ok() ? absl::UnavailableError("the server ended the stream early")
                          : end;
        }
        if (response.has_error()) {
          return rpc::FromRpcStatus(response.error());
        }
        r.decision = response.action().decision();
        if (r.decision.improved()) ++r.improvements;
        if (!args.quiet) {
          std::cout << absl::StrFormat(
              "step %3d  %-12s at %-22s %-18s do %-6s secured %s%s\n", step, r.id,
              r.decision.state(), RuleText(r.decision.rule()), r.decision.action(),
              List(r.decision.secured()), r.decision.improved() ? "  (improved)" : "");
        }
      }
    }
    if (absl::Status s = stream->Finish(); !s.ok()) return s;
    std::map<std::string, int> outcome;
    for (const Robot& r : robots) {
      ++outcome[r.decision.node().empty() ? "nothing satisfied" : r.decision.node()];
    }
    std::cout << args.robots << " robots, " << args.steps
              << " steps each; final nodes:\n";
    for (const auto& [node, n] : outcome) std::cout << "  " << node << ": " << n << "\n";
    return absl::OkStatus();
  });
}

}  // namespace

Subcommand AddFleetCommand(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* fleet = app.add_subcommand(
      "fleet",
      "Run a simulated robot fleet against a server: robots start at --state, take the\n"
      "server's actions, move by sampling the model (read locally), and stream their\n"
      "observations; prints each robot's run and the outcome classes reached.");
  fleet->add_option("session", args->session, "Session id")->required();
  fleet->add_option("model", args->files.model, "The session's model, for sampling moves")
      ->required();
  fleet->add_option("--lab", args->files.lab, "PRISM label file");
  fleet->add_option("--sta", args->files.sta, "PRISM state file");
  fleet->add_option("--state", args->states, "Start state")->required()->expected(1);
  fleet->add_option("--robots", args->robots, "Robots (default 4)")
      ->check(CLI::Range(1, 100000));
  fleet->add_option("--steps", args->steps, "Steps per robot (default 20)")
      ->check(CLI::Range(1, 1000000));
  fleet->add_option("--seed", args->seed, "Random seed (default 1)");
  fleet->add_flag("-q,--quiet", args->quiet, "Only the summary");

  AddConnection(fleet, args->connection);
  return {fleet, [args] { return RunFleet(*args); }};
}

}  // namespace opportune::cli
