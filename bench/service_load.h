// What the service benchmarks share: robots that follow the server's advice through a
// sampled model, and the CPU time a server process has used (from /proc).
#ifndef OPPORTUNE_BENCH_SERVICE_LOAD_H_
#define OPPORTUNE_BENCH_SERVICE_LOAD_H_

#include <sys/types.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/mdp/mdp.h"
#include "core/mdp/sampling.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::bench {

// A simulated robot: where it is, what the server told it to do, its last seq.
struct Walker {
  std::string id;
  mdp::StateIndex state;
  std::string action;
  uint64_t seq = 0;

  // Takes the advised action and reports where it landed (the next update).
  v1::RobotUpdate Step(const mdp::Mdp& m, const std::string& session_id,
                       std::mt19937_64& rng) {
    v1::RobotUpdate u;
    u.set_session_id(session_id);
    u.set_robot_id(id);
    u.set_seq(++seq);
    // Robots whose battery is spent keep reporting (idle): the same work per update.
    const mdp::StateIndex next =
        m.successor(mdp::SampleTransition(m, mdp::ChoiceNamed(m, state, action), rng));
    u.set_state(m.StateName(next));
    u.set_action(action);
    state = next;
    return u;
  }
};

// CPU seconds (user + system) a process has used so far, from /proc/PID/stat.
inline double CpuSeconds(pid_t pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/stat"));
  std::string stat((std::istreambuf_iterator<char>(in)),
                   std::istreambuf_iterator<char>());
  const size_t end = stat.rfind(')');  // the command name may hold spaces
  if (end == std::string::npos) return 0;
  std::vector<std::string> fields = absl::StrSplit(stat.substr(end + 2), ' ');
  if (fields.size() < 13) return 0;
  // After the name: state is field 3 of the file, utime 14 and stime 15.
  const auto ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
  return (std::stod(fields[11]) + std::stod(fields[12])) / ticks;
}

// Context switches (voluntary and not) of all of a process's threads so far, from
// /proc/PID/task/*/status: a thread handing work to another costs one at least.
inline double ContextSwitches(pid_t pid) {
  double total = 0;
  std::error_code error;
  for (const auto& task :
       std::filesystem::directory_iterator(absl::StrCat("/proc/", pid, "/task"), error)) {
    std::ifstream in(task.path() / "status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.find("ctxt_switches:") == std::string::npos) continue;
      total += std::stod(line.substr(line.find(':') + 1));
    }
  }
  return total;
}

}  // namespace opportune::bench

#endif  // OPPORTUNE_BENCH_SERVICE_LOAD_H_
