// What the remote subcommands of `opportune` share: their arguments, the connection
// options, the one place where they connect and report errors, and how decisions and
// sessions are printed.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMON_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMON_H_

#include <cstdint>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "clients/cpp/opportune_client.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::cli {

struct RemoteArgs {
  client::ClientOptions connection;
  // session create
  client::ModelFileNames files;
  std::string spec;
  std::vector<std::string> starts;
  bool from_initial = false;
  bool positive = false;
  std::string opportunism = "qualitative";  // or "max-probability"
  bool probabilities = false;  // session create: p* and p*_W; robot add, act: p*_W
  double epsilon = 0;          // of the certified intervals (0: the server's 1e-6)
  std::string name;
  bool quiet = false;
  // the session, robot and update others refer to
  std::string session;
  std::string robot;
  std::string request_id;  // robot add: makes a retry of the creation safe
  std::vector<std::string> states;
  std::string action;
  uint64_t seq = 0;
  bool resync = false;
  // fleet
  int robots = 4;
  int steps = 20;
  uint64_t seed = 1;
  // session list, robot list: the pages' size (the lists follow every page)
  int page_size = client::Client::kListPageSize;
  // export
  std::string format = "graph";
  std::string output;
};

// --server, --token and the TLS options (with OPPORTUNE_SERVER, OPPORTUNE_TOKEN).
void AddConnection(CLI::App* cmd, client::ClientOptions& c);

// "opportune COMMAND: CODE: message [REASON] (field F)"; the input-error exit status.
int FailRemote(absl::string_view command, const absl::Status& s);

// Connects, runs `call` and reports what fails through FailRemote; 0 on success.
int WithClient(absl::string_view command, const client::ClientOptions& options,
               absl::FunctionRef<absl::Status(client::Client&)> call);

// --page-size of the list subcommands (every page is listed; this sets their size).
void AddPageSize(CLI::App* cmd, RemoteArgs& args);

// --opportunism (qualitative, max-probability); --positive is then the qualitative mode.
void AddOpportunism(CLI::App* cmd, RemoteArgs& args);
// The mode --opportunism and --positive select; `otherwise` when neither does.
v1::Mode ModeOf(const RemoteArgs& args, v1::Mode otherwise);

const char* RuleText(v1::Rule rule);
std::string List(const google::protobuf::RepeatedPtrField<std::string>& items);
void PrintDecision(const v1::Decision& d, absl::string_view indent = "  ");
void PrintSession(const v1::Session& s);

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMON_H_
