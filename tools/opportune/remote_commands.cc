#include "tools/opportune/remote_commands.h"

#include <unistd.h>

#include <cmath>
#include <iostream>
#include <random>

#include "absl/functional/function_ref.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/mdp/model_files.h"
#include "core/mdp/sampling.h"
#include "core/util/text_file.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "proto/status_details.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {
namespace {

// "opportune act: message [REASON] (field: seq)" with the server's details.
int FailRemote(absl::string_view command, const absl::Status& s) {
  std::string text = std::string(s.message());
  if (const std::string reason = rpc::ReasonOf(s); !reason.empty()) {
    absl::StrAppend(&text, " [", reason, "]");
  }
  if (const std::string field = rpc::FieldOf(s); !field.empty()) {
    absl::StrAppend(&text, " (field ", field, ")");
  }
  return Fail(command,
              absl::Status(s.code(),
                           absl::StrCat(absl::StatusCodeToString(s.code()), ": ", text)));
}

// Connects, runs `call` and reports what fails as "opportune COMMAND: CODE: message
// [REASON] (field F)": the one place where remote subcommands connect and fail.
int WithClient(absl::string_view command, const client::ClientOptions& options,
               absl::FunctionRef<absl::Status(client::Client&)> call) {
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(options);
  if (!c.ok()) return FailRemote(command, c.status());
  if (absl::Status s = call(**c); !s.ok()) return FailRemote(command, s);
  return 0;
}

const char* RuleText(v1::Rule rule) {
  switch (rule) {
    case v1::RULE_SASI:
      return "SASI";
    case v1::RULE_SPI:
      return "SPI";
    case v1::RULE_ALMOST_SURE:
      return "almost-sure";
    case v1::RULE_NO_WINNING_ACTION:
      return "no winning action";
    default:
      return "?";
  }
}

std::string List(const google::protobuf::RepeatedPtrField<std::string>& items) {
  return absl::StrCat("[", absl::StrJoin(items, ", "), "]");
}

void PrintDecision(const v1::Decision& d, absl::string_view indent = "  ") {
  std::cout << indent << "rule:        " << RuleText(d.rule()) << "\n"
            << indent << "do:          " << d.action()
            << "   (allowed: " << absl::StrJoin(d.actions(), ", ") << ")\n"
            << indent << "secured now: " << List(d.secured()) << "\n";
  if (!d.aim().empty()) {
    std::cout << indent << "aims at:     " << d.aim() << "\n";
  } else if (d.improvement_targets_size() > 0) {
    std::cout << indent << "improves to: one of " << List(d.improvement_targets())
              << "\n";
  }
  std::cout << indent << "improvements in sequence: " << d.guaranteed() << " guaranteed, "
            << d.possible() << " possible\n"
            << indent << "why:         " << d.explanation() << "\n";
}

void PrintSession(const v1::Session& s) {
  std::cout << "session " << s.id() << (s.display_name().empty() ? "" : " (")
            << s.display_name() << (s.display_name().empty() ? "" : ")") << "\n";
  if (!s.solved()) {
    std::cout << "  not solved yet (restored; solved again on first use), " << s.robots()
              << " robots\n";
    return;
  }
  const v1::Sizes& z = s.sizes();
  std::cout << "  model: " << z.model_states() << " states, " << z.model_transitions()
            << " transitions; product: " << z.product_states() << " states, "
            << z.product_transitions() << " transitions; " << z.preference_nodes()
            << " preference nodes\n"
            << "  automaton " << (s.automaton_cache_hit() ? "from the cache" : "compiled")
            << ", solution " << (s.plan_cache_hit() ? "from the cache" : "solved")
            << absl::StrFormat(" in %.1f ms", s.solve_seconds() * 1e3) << "; "
            << s.robots() << " robots\n";
  for (const v1::PreferenceNodeInfo& n : s.nodes()) {
    std::vector<std::string> better;
    for (int b : n.better()) better.push_back(s.nodes(b).name());
    std::cout << "  node " << n.id() << ": " << n.name();
    if (!better.empty())
      std::cout << "  (worse than " << absl::StrJoin(better, ", ") << ")";
    std::cout << "\n";
  }
  for (const v1::StartSummary& st : s.initial()) {
    std::cout << "  from " << st.state() << ": secures " << List(st.securable()) << " ("
              << RuleText(st.rule()) << ", " << st.action() << "), " << st.guaranteed()
              << " improvements guaranteed, " << st.possible() << " possible\n";
  }
}

void AddConnection(CLI::App* cmd, client::ClientOptions& c) {
  cmd->add_option("--server", c.target, "Server address HOST:PORT")
      ->envname("OPPORTUNE_SERVER")
      ->capture_default_str();
  cmd->add_option("--token", c.token, "Bearer token")->envname("OPPORTUNE_TOKEN");
  cmd->add_option("--tls-ca", c.tls_ca, "Use TLS; trust this CA (PEM)");
  cmd->add_option("--tls-cert", c.tls_cert, "Client certificate (PEM) for mutual TLS");
  cmd->add_option("--tls-key", c.tls_key, "Client key (PEM) for mutual TLS");
  cmd->add_option("--tls-server-name", c.tls_server_name,
                  "Name to check in the server's certificate");
}

client::ModelFileNames Files(const RemoteArgs& a) { return a.files; }

}  // namespace

RemoteCommands::RemoteCommands(CLI::App& app) {
  CLI::App* session = app.add_subcommand("session", "Sessions on an opportune-server");
  session->require_subcommand(1);
  session_create_ = session->add_subcommand(
      "create",
      "Create a session from a model and a preference specification: the server solves\n"
      "it (progress on the terminal) and prints the summary; stdout's last line is the "
      "id.");
  session_create_
      ->add_option("model", args_.files.model, "A .json, .grid or PRISM .tra model")
      ->required();
  session_create_->add_option("--lab", args_.files.lab, "PRISM label file");
  session_create_->add_option("--sta", args_.files.sta, "PRISM state file");
  session_create_->add_option("--spec", args_.spec, "Preference specification")
      ->required();
  session_create_->add_option("--start", args_.starts,
                              "Where robots may start (repeatable; default: anywhere)");
  session_create_->add_flag("--from-initial", args_.from_initial,
                            "Plan from the model's initial states only");
  session_create_->add_flag("--positive", args_.positive,
                            "Session mode: allow SPI when SASI is undefined");
  session_create_->add_option("--name", args_.name, "Display name");
  session_create_->add_flag("-q,--quiet", args_.quiet, "Print only the session id");
  session_list_ = session->add_subcommand("list", "The caller's sessions");
  session_get_ = session->add_subcommand("get", "One session's summary");
  session_get_->add_option("session", args_.session, "Session id")->required();
  session_delete_ = session->add_subcommand("delete", "Delete a session and its robots");
  session_delete_->add_option("session", args_.session, "Session id")->required();

  CLI::App* robot = app.add_subcommand("robot", "Robots of a session");
  robot->require_subcommand(1);
  robot_add_ =
      robot->add_subcommand("add", "Add a robot at a state; prints its first action");
  robot_add_->add_option("session", args_.session, "Session id")->required();
  robot_add_->add_option("--id", args_.robot, "Robot id (default: chosen by the server)");
  robot_add_->add_option("--state", args_.states, "Start state, e.g. x=2,y=1,battery=4")
      ->required()
      ->expected(1);
  robot_add_->add_flag("--positive", args_.positive, "Allow SPI when SASI is undefined");

  act_ = app.add_subcommand(
      "act",
      "Ask a server for the action at a state: with --robot, report the robot's update\n"
      "number --seq (observed --state after --action); without, a fresh start at each "
      "--state.");
  act_->add_option("session", args_.session, "Session id")->required();
  act_->add_option("--robot", args_.robot, "Robot id");
  act_->add_option("--seq", args_.seq, "The update's sequence number (robot's seq + 1)");
  act_->add_option("--state", args_.states, "Observed state (repeatable without --robot)")
      ->required();
  act_->add_option("--action", args_.action, "The action the robot took");
  act_->add_flag("--positive", args_.positive, "Allow SPI (stateless answers only)");
  act_->add_flag("--resync", args_.resync,
                 "The robot was moved: accept --state whatever the model says");

  fleet_ = app.add_subcommand(
      "fleet",
      "Run a simulated robot fleet against a server: robots start at --state, take the\n"
      "server's actions, move by sampling the model (read locally), and stream their\n"
      "observations; prints each robot's run and the outcome classes reached.");
  fleet_->add_option("session", args_.session, "Session id")->required();
  fleet_
      ->add_option("model", args_.files.model, "The session's model, for sampling moves")
      ->required();
  fleet_->add_option("--lab", args_.files.lab, "PRISM label file");
  fleet_->add_option("--sta", args_.files.sta, "PRISM state file");
  fleet_->add_option("--state", args_.states, "Start state")->required()->expected(1);
  fleet_->add_option("--robots", args_.robots, "Robots (default 4)")
      ->check(CLI::Range(1, 100000));
  fleet_->add_option("--steps", args_.steps, "Steps per robot (default 20)")
      ->check(CLI::Range(1, 1000000));
  fleet_->add_option("--seed", args_.seed, "Random seed (default 1)");
  fleet_->add_flag("-q,--quiet", args_.quiet, "Only the summary");

  export_ = app.add_subcommand("export", "Export a session's preference automaton");
  export_->add_option("session", args_.session, "Session id")->required();
  export_
      ->add_option("--format", args_.format,
                   "graph (preference graph, DOT; default), dot (automaton), json, hoa")
      ->check(CLI::IsMember({"graph", "dot", "json", "hoa"}));
  export_->add_option("-o,--output", args_.output, "Write to FILE instead of stdout");

  status_ = app.add_subcommand("status", "The server's version, sessions and caches");
  health_ = app.add_subcommand(
      "health",
      "Probe a server with the standard gRPC health protocol: prints SERVING and exits "
      "0,\n"
      "or prints the status and exits 1 (for container health checks and probes).");

  for (CLI::App* cmd : {session_create_, session_list_, session_get_, session_delete_,
                        robot_add_, act_, fleet_, export_, status_, health_}) {
    AddConnection(cmd, args_.connection);
  }
}

int RemoteCommands::Run() {
  if (session_create_->parsed()) return CreateSession();
  if (session_list_->parsed()) return ListSessions();
  if (session_get_->parsed()) return GetSession();
  if (session_delete_->parsed()) return DeleteSession();
  if (robot_add_->parsed()) return AddRobot();
  if (act_->parsed()) return Act();
  if (fleet_->parsed()) return Fleet();
  if (export_->parsed()) return Export();
  if (status_->parsed()) return Status();
  if (health_->parsed()) return Health();
  return -1;
}

int RemoteCommands::CreateSession() const {
  return WithClient(
      "session create", args_.connection, [&](client::Client& c) -> absl::Status {
        v1::CreateSessionRequest request;
        absl::StatusOr<v1::ModelSource> model = c.ModelFromFiles(Files(args_));
        if (!model.ok()) return model.status();
        *request.mutable_model() = *std::move(model);
        std::string text;
        if (absl::Status s = ReadTextFile(args_.spec, text); !s.ok()) {
          return s;
        }
        request.mutable_specification()->set_text(text);
        request.mutable_specification()->set_name(
            args_.spec.substr(args_.spec.rfind('/') + 1));
        for (const std::string& s : args_.starts)
          request.mutable_options()->add_starts(s);
        request.mutable_options()->set_plan_from_initial_states(args_.from_initial);
        request.mutable_options()->set_mode(args_.positive ? v1::MODE_ALLOW_POSITIVE
                                                           : v1::MODE_ALMOST_SURE_ONLY);
        request.set_display_name(args_.name);
        const bool bar = isatty(STDERR_FILENO) != 0 && !args_.quiet;
        auto progress = [&](const v1::Progress& p) {
          if (!bar) return;
          const int width = 30;
          const int filled = static_cast<int>(std::lround(p.fraction() * width));
          std::cerr << "\r[" << std::string(size_t(filled), '#')
                    << std::string(size_t(width - filled), ' ') << "] "
                    << absl::StrFormat("%3.0f%% %-28s", p.fraction() * 100, p.phase())
                    << std::flush;
        };
        absl::StatusOr<v1::Session> session = c.CreateSession(request, progress);
        if (bar) std::cerr << "\n";
        if (!session.ok()) return session.status();
        if (!args_.quiet) PrintSession(*session);
        std::cout << session->id() << "\n";
        return absl::OkStatus();
      });
}

int RemoteCommands::ListSessions() const {
  return WithClient(
      "session list", args_.connection, [&](client::Client& c) -> absl::Status {
        absl::StatusOr<std::vector<v1::Session>> sessions = c.ListSessions();
        if (!sessions.ok()) return sessions.status();
        for (const v1::Session& s : *sessions) {
          std::cout << s.id() << "  " << (s.solved() ? "solved" : "restored") << "  "
                    << s.robots() << " robots  " << s.display_name() << "\n";
        }
        return absl::OkStatus();
      });
}

int RemoteCommands::GetSession() const {
  return WithClient("session get", args_.connection,
                    [&](client::Client& c) -> absl::Status {
                      absl::StatusOr<v1::Session> s = c.GetSession(args_.session);
                      if (!s.ok()) return s.status();
                      PrintSession(*s);
                      return absl::OkStatus();
                    });
}

int RemoteCommands::DeleteSession() const {
  return WithClient("session delete", args_.connection,
                    [&](client::Client& c) -> absl::Status {
                      if (absl::Status s = c.DeleteSession(args_.session); !s.ok()) {
                        return s;
                      }
                      std::cout << "deleted " << args_.session << "\n";
                      return absl::OkStatus();
                    });
}

int RemoteCommands::AddRobot() const {
  return WithClient(
      "robot add", args_.connection, [&](client::Client& c) -> absl::Status {
        v1::CreateRobotRequest request;
        request.set_session_id(args_.session);
        request.set_robot_id(args_.robot);
        request.set_state(args_.states.front());
        if (args_.positive) request.set_mode(v1::MODE_ALLOW_POSITIVE);
        absl::StatusOr<v1::Robot> r = c.CreateRobot(request);
        if (!r.ok()) return r.status();
        std::cout << "robot " << r->robot_id() << " at " << r->decision().state()
                  << " (seq 0; the next update is seq 1):\n";
        PrintDecision(r->decision());
        return absl::OkStatus();
      });
}

int RemoteCommands::Act() const {
  if (!args_.robot.empty() && args_.states.size() != 1) {
    return Fail("act", absl::InvalidArgumentError("a robot update has one --state"));
  }
  return WithClient("act", args_.connection, [&](client::Client& c) -> absl::Status {
    for (const std::string& state : args_.states) {
      v1::GetActionRequest request;
      request.set_session_id(args_.session);
      request.set_robot_id(args_.robot);
      request.set_seq(args_.seq);
      request.set_state(state);
      request.set_action(args_.action);
      request.set_resync(args_.resync);
      if (args_.positive) request.set_mode(v1::MODE_ALLOW_POSITIVE);
      absl::StatusOr<v1::ActionResponse> a = c.GetAction(request);
      if (!a.ok()) return a.status();
      std::cout << "at " << a->decision().state()
                << (args_.robot.empty()
                        ? " (nothing satisfied yet)"
                        : absl::StrCat(" (robot ", args_.robot, ", seq ", a->seq(),
                                       a->replayed() ? ", replayed" : "", ")"))
                << ":\n";
      PrintDecision(a->decision());
    }
    return absl::OkStatus();
  });
}

int RemoteCommands::Fleet() const {
  return WithClient("fleet", args_.connection, [&](client::Client& c) -> absl::Status {
    mdp::ModelFiles files{args_.files.model, args_.files.lab, args_.files.sta};
    absl::StatusOr<mdp::Mdp> model = mdp::LoadModelFiles(files);
    if (!model.ok()) return model.status();
    const mdp::Mdp& m = *model;
    absl::StatusOr<mdp::StateIndex> start = mdp::ParseState(m, args_.states.front());
    if (!start.ok()) return start.status();

    struct Robot {
      std::string id;
      mdp::StateIndex state;
      v1::Decision decision;
      int improvements = 0;
    };
    std::vector<Robot> robots;
    for (int i = 0; i < args_.robots; ++i) {
      v1::CreateRobotRequest request;
      request.set_session_id(args_.session);
      request.set_robot_id(absl::StrCat("fleet-", args_.seed, "-", i));
      request.set_state(args_.states.front());
      absl::StatusOr<v1::Robot> r = c.CreateRobot(request);
      if (!r.ok()) return r.status();
      robots.push_back({r->robot_id(), *start, r->decision(), 0});
    }
    std::mt19937_64 rng(args_.seed);
    std::unique_ptr<client::ActionStream> stream = c.OpenActionStream(args_.session);
    for (int step = 1; step <= args_.steps; ++step) {
      // Move every robot by the model, then send the fleet's observations at once.
      for (Robot& r : robots) {
        const mdp::ChoiceIndex choice = mdp::ChoiceNamed(m, r.state, r.decision.action());
        const mdp::StateIndex next = m.successor(mdp::SampleTransition(m, choice, rng));
        v1::RobotUpdate update;
        update.set_session_id(args_.session);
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
        if (!args_.quiet) {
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
    std::cout << args_.robots << " robots, " << args_.steps
              << " steps each; final nodes:\n";
    for (const auto& [node, n] : outcome) std::cout << "  " << node << ": " << n << "\n";
    return absl::OkStatus();
  });
}

int RemoteCommands::Export() const {
  return WithClient("export", args_.connection, [&](client::Client& c) -> absl::Status {
    const v1::ExportFormat format = args_.format == "dot"    ? v1::EXPORT_FORMAT_DOT
                                    : args_.format == "json" ? v1::EXPORT_FORMAT_JSON
                                    : args_.format == "hoa"  ? v1::EXPORT_FORMAT_HOA
                                                             : v1::EXPORT_FORMAT_GRAPH;
    absl::StatusOr<v1::ExportAutomatonResponse> e =
        c.ExportAutomaton(args_.session, format);
    if (!e.ok()) return e.status();
    if (absl::Status s = WriteTextFile(args_.output, e->content()); !s.ok()) {
      return s;
    }
    return absl::OkStatus();
  });
}

int RemoteCommands::Health() const {
  client::ClientOptions options = args_.connection;
  options.deadline = std::chrono::milliseconds(5000);
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(options);
  if (!c.ok()) return FailRemote("health", c.status());
  auto stub = grpc::health::v1::Health::NewStub((*c)->channel());
  grpc::ClientContext context;
  (*c)->Prepare(context, "", options.deadline);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status s =
      stub->Check(&context, grpc::health::v1::HealthCheckRequest(), &response);
  if (!s.ok()) {
    std::cout << "UNREACHABLE: " << s.error_message() << "\n";
    return 1;
  }
  std::cout << grpc::health::v1::HealthCheckResponse::ServingStatus_Name(
                   response.status())
            << "\n";
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

int RemoteCommands::Status() const {
  return WithClient("status", args_.connection, [&](client::Client& c) -> absl::Status {
    absl::StatusOr<v1::ServerStatus> s = c.GetServerStatus();
    if (!s.ok()) return s.status();
    auto cache = [](const v1::CacheStats& k) {
      return absl::StrFormat(
          "%d entries, %d hits, %d misses, %d evictions, %.1f of %.0f MiB", k.entries(),
          k.hits(), k.misses(), k.evictions(), double(k.bytes()) / (1 << 20),
          double(k.capacity_bytes()) / (1 << 20));
    };
    std::cout << "opportune-server " << s->version()
              << (s->serving() ? ", serving" : ", draining")
              << "\n  sessions: " << s->sessions() << ", robots: " << s->robots()
              << ", blobs: " << s->blobs()
              << "\n  automaton cache: " << cache(s->automaton_cache())
              << "\n  plan cache: " << cache(s->plan_cache()) << "\n";
    return absl::OkStatus();
  });
}

}  // namespace opportune::cli
