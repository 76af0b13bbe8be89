// `opportune session|robot|act|fleet|export|status|health`: talk to an opportune-server.
#ifndef OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMANDS_H_
#define OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMANDS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "clients/cpp/opportune_client.h"

namespace opportune::cli {

struct RemoteArgs {
  client::ClientOptions connection;
  // session create
  client::ModelFileNames files;
  std::string spec;
  std::vector<std::string> starts;
  bool from_initial = false;
  bool positive = false;
  std::string name;
  bool quiet = false;
  // the session, robot and update others refer to
  std::string session;
  std::string robot;
  std::vector<std::string> states;
  std::string action;
  uint64_t seq = 0;
  bool resync = false;
  // fleet
  int robots = 4;
  int steps = 20;
  uint64_t seed = 1;
  // export
  std::string format = "graph";
  std::string output;
};

class RemoteCommands {
 public:
  explicit RemoteCommands(CLI::App& app);
  // The exit status of the remote subcommand that was parsed, or -1 if none was.
  int Run();

 private:
  int CreateSession() const;
  int ListSessions() const;
  int GetSession() const;
  int DeleteSession() const;
  int AddRobot() const;
  int Act() const;
  int Fleet() const;
  int Export() const;
  int Status() const;
  int Health() const;

  RemoteArgs args_;
  CLI::App* session_create_ = nullptr;
  CLI::App* session_list_ = nullptr;
  CLI::App* session_get_ = nullptr;
  CLI::App* session_delete_ = nullptr;
  CLI::App* robot_add_ = nullptr;
  CLI::App* act_ = nullptr;
  CLI::App* fleet_ = nullptr;
  CLI::App* export_ = nullptr;
  CLI::App* status_ = nullptr;
  CLI::App* health_ = nullptr;
};

}  // namespace opportune::cli

#endif  // OPPORTUNE_TOOLS_OPPORTUNE_REMOTE_COMMANDS_H_
