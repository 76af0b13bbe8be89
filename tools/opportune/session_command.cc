#include "tools/opportune/session_command.h"

#include <unistd.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"
#include "tools/opportune/remote_common.h"

namespace opportune::cli {
namespace {

int RunCreateSession(const RemoteArgs& args) {
  return WithClient(
      "session create", args.connection, [&](client::Client& c) -> absl::Status {
        v1::CreateSessionRequest request;
        absl::StatusOr<v1::ModelSource> model = c.ModelFromFiles(args.files);
        if (!model.ok()) return model.status();
        *request.mutable_model() = *std::move(model);
        std::string text;
        if (absl::Status s = ReadTextFile(args.spec, text); !s.ok()) {
          return s;
        }
        request.mutable_specification()->set_text(text);
        request.mutable_specification()->set_name(
            args.spec.substr(args.spec.rfind('/') + 1));
        for (const std::string& s : args.starts) request.mutable_options()->add_starts(s);
        request.mutable_options()->set_plan_from_initial_states(args.from_initial);
        request.mutable_options()->set_mode(ModeOf(args, v1::MODE_ALMOST_SURE_ONLY));
        request.mutable_options()->set_improvement_probabilities(args.probabilities);
        request.mutable_options()->set_node_probabilities(args.probabilities);
        request.mutable_options()->set_probability_epsilon(args.epsilon);
        request.set_display_name(args.name);
        const bool bar = isatty(STDERR_FILENO) != 0 && !args.quiet;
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
        if (!args.quiet) PrintSession(*session);
        std::cout << session->id() << "\n";
        return absl::OkStatus();
      });
}

int RunListSessions(const RemoteArgs& args) {
  return WithClient(
      "session list", args.connection, [&](client::Client& c) -> absl::Status {
        absl::StatusOr<std::vector<v1::Session>> sessions =
            c.ListSessions(args.page_size);
        if (!sessions.ok()) return sessions.status();
        for (const v1::Session& s : *sessions) {
          std::cout << s.id() << "  " << (s.solved() ? "solved" : "restored") << "  "
                    << s.robots() << " robots  " << s.display_name() << "\n";
        }
        return absl::OkStatus();
      });
}

int RunGetSession(const RemoteArgs& args) {
  return WithClient("session get", args.connection,
                    [&](client::Client& c) -> absl::Status {
                      absl::StatusOr<v1::Session> s = c.GetSession(args.session);
                      if (!s.ok()) return s.status();
                      PrintSession(*s);
                      return absl::OkStatus();
                    });
}

int RunDeleteSession(const RemoteArgs& args) {
  return WithClient("session delete", args.connection,
                    [&](client::Client& c) -> absl::Status {
                      if (absl::Status s = c.DeleteSession(args.session); !s.ok()) {
                        return s;
                      }
                      std::cout << "deleted " << args.session << "\n";
                      return absl::OkStatus();
                    });
}

}  // namespace

std::vector<Subcommand> AddSessionCommands(CLI::App& app) {
  auto args = std::make_shared<RemoteArgs>();
  CLI::App* session = app.add_subcommand("session", "Sessions on an opportune-server");
  session->require_subcommand(1);
  CLI::App* session_create = session->add_subcommand(
      "create",
      "Create a session from a model and a preference specification: the server solves\n"
      "it (progress on the terminal) and prints the summary; stdout's last line is the "
      "id.");
  session_create
      ->add_option("model", args->files.model, "A .json, .grid or PRISM .tra model")
      ->required();
  session_create->add_option("--lab", args->files.lab, "PRISM label file");
  session_create->add_option("--sta", args->files.sta, "PRISM state file");
  session_create->add_option("--spec", args->spec, "Preference specification")
      ->required();
  session_create->add_option("--start", args->starts,
                             "Where robots may start (repeatable; default: anywhere)");
  session_create->add_flag("--from-initial", args->from_initial,
                           "Plan from the model's initial states only");
  session_create->add_flag("--positive", args->positive,
                           "Session mode: allow SPI when SASI is undefined");
  AddOpportunism(session_create, *args);
  session_create->add_flag("--probabilities", args->probabilities,
                           "Compute p* (in every decision) and p*_W (on request: "
                           "--probabilities of robot add and act)");
  session_create
      ->add_option("--epsilon", args->epsilon,
                   "Width of the probabilities' certified intervals (default 1e-6)")
      ->check(CLI::Range(1e-10, 0.1));
  session_create->add_option("--name", args->name, "Display name");
  session_create->add_flag("-q,--quiet", args->quiet, "Print only the session id");
  CLI::App* session_list = session->add_subcommand("list", "The caller's sessions");
  AddPageSize(session_list, *args);
  CLI::App* session_get = session->add_subcommand("get", "One session's summary");
  session_get->add_option("session", args->session, "Session id")->required();
  CLI::App* session_delete =
      session->add_subcommand("delete", "Delete a session and its robots");
  session_delete->add_option("session", args->session, "Session id")->required();

  for (CLI::App* cmd : {session_create, session_list, session_get, session_delete}) {
    AddConnection(cmd, args->connection);
  }
  return {{session_create, [args] { return RunCreateSession(*args); }},
          {session_list, [args] { return RunListSessions(*args); }},
          {session_get, [args] { return RunGetSession(*args); }},
          {session_delete, [args] { return RunDeleteSession(*args); }}};
}

}  // namespace opportune::cli
