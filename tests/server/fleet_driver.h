// A fleet that streams through a proxy while replicas die: robots whose trajectories a
// local executor decides (seeded, so two processes can agree on them), one client
// thread per session streaming a step of every robot at a time, reconnecting and
// resuming from GetRobot's seq when its stream breaks. Used by the failover test
// (processes on loopback) and the container test (containers behind nginx).
#ifndef OPPORTUNE_TESTS_SERVER_FLEET_DRIVER_H_
#define OPPORTUNE_TESTS_SERVER_FLEET_DRIVER_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "clients/cpp/opportune_client.h"
#include "core/planning/plan.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::testing {

struct FleetRobot {
  std::string id;
  std::string start;                     // its state name at seq 0
  std::vector<v1::RobotUpdate> updates;  // seq i + 1 at [i]
  std::vector<v1::Decision> expected;    // the local executor's decision after each
};
struct FleetRun {
  std::string session;
  std::vector<FleetRobot> robots;
};

// Trajectories of `steps` updates for `robots` robots of `session`, from `seed`.
FleetRun PlanFleetRun(const std::shared_ptr<const planning::Plan>& plan,
                      const std::string& session, int robots, uint64_t steps,
                      uint64_t seed);
// Creates the robots of `run` at their starts.
absl::Status CreateFleetRobots(client::Client& client, const FleetRun& run);

struct FleetOutcome {
  int errors = 0;        // broken streams, error answers, failed GetRobot retries
  int mismatches = 0;    // answers that differ from the local executor's
  int acknowledged = 0;  // updates answered with an action
  std::vector<std::string> failures;  // a robot no replica answered for, and why
};
// Streams every run to its last update, from where the server is (GetRobot), pausing
// `round_pause` after each step of a run's robots (a fleet that lasts long enough for
// something to happen to it). `under_way` is called once, from the calling thread,
// when `under_way_after` updates have been acknowledged (the moment to kill a
// replica); until it returns, the runs hold their streams open and send nothing more.
// Waits at most 30 s for a replica after a broken stream.
FleetOutcome DriveFleet(const client::ClientOptions& options,
                        const std::vector<FleetRun>& runs, int under_way_after,
                        const std::function<void()>& under_way,
                        std::chrono::milliseconds round_pause = {});

// Every robot exists, at its last update, with the local executor's last decision.
void ExpectFleetFinished(client::Client& client, const std::vector<FleetRun>& runs);

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_FLEET_DRIVER_H_
