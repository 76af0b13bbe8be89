// Scale-out on loopback (tests/server/local_cluster.h: redis-server, replicas on the
// shared Redis store, nginx hashing the session header, the shipped config):
// stream throughput through the proxy with 1 and 3 replicas (the scaling ratio), and
// the failover time: from `kill -9` of the replica serving a stream to the first
// successful action after the client reconnects through the proxy and resumes.
// Everything runs on this machine, clients included. Not a test: nothing is asserted.
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "bench/service_load.h"
#include "core/mdp/gridworld.h"
#include "tests/server/local_cluster.h"

namespace opportune::bench {
namespace {

using testing::LocalCluster;

constexpr int kSessions = 6;
constexpr int kRobotsPerSession = 32;

mdp::Mdp RunningExample() {
  return mdp::BuildGridworld(
             mdp::ParseGridworld(testing::ReadExample("cleaning-robot.grid")).value())
      .value();
}

// A session of the running example (PO2) with `robots` robots at the initial state.
absl::StatusOr<std::pair<std::string, std::vector<Walker>>> MakeFleet(
    client::Client& client, const mdp::Mdp& m, int robots, const std::string& prefix) {
  absl::StatusOr<v1::Session> session =
      client.CreateSession(testing::RunningExampleRequest("po2.pref"));
  if (!session.ok()) return session.status();
  std::vector<Walker> fleet;
  const mdp::StateIndex start = m.initial_states().front();
  for (int i = 0; i < robots; ++i) {
    v1::CreateRobotRequest create;
    create.set_session_id(session->id());
    create.set_robot_id(absl::StrCat(prefix, i));
    create.set_state(m.StateName(start));
    absl::StatusOr<v1::Robot> r = client.CreateRobot(create);
    if (!r.ok()) return r.status();
    fleet.push_back({create.robot_id(), start, r->decision().action(), 0});
  }
  return std::make_pair(session->id(), std::move(fleet));
}

// Updates per second through the proxy: one client (own connection) per session, its
// robots pipelined on one stream, for `window`; `batched`: the robots in two halves,
// each half one StreamActionBatches message, both in flight.
double Throughput(int replicas, bool batched) {
  absl::StatusOr<std::unique_ptr<LocalCluster>> cluster = LocalCluster::Start(replicas);
  if (!cluster.ok()) {
    std::printf("  %d replica(s): %s\n", replicas, cluster.status().ToString().c_str());
    return 0;
  }
  const mdp::Mdp m = RunningExample();
  std::vector<std::unique_ptr<client::Client>> clients;
  std::vector<std::pair<std::string, std::vector<Walker>>> fleets;
  for (int k = 0; k < kSessions; ++k) {
    clients.push_back(client::Client::Connect((*cluster)->ProxyOptions()).value());
    auto fleet = MakeFleet(*clients.back(), m, kRobotsPerSession, "robot-");
    if (!fleet.ok()) {
      std::printf("  %d replica(s): %s\n", replicas, fleet.status().ToString().c_str());
      return 0;
    }
    fleets.push_back(*std::move(fleet));
  }
  std::vector<int> held;  // sessions each replica holds after the run
  std::atomic<uint64_t> done{0};
  std::atomic<int> errors{0};
  double cpu_before = 0;
  for (auto& r : (*cluster)->replicas()) cpu_before += CpuSeconds(r->pid());
  const absl::Time begin = absl::Now();
  const absl::Duration window = absl::Seconds(3);
  std::vector<std::thread> threads;
  for (int k = 0; k < kSessions; ++k) {
    threads.emplace_back([&, k] {
      auto& [session, fleet] = fleets[size_t(k)];
      std::mt19937_64 rng(uint64_t(k) + 1);
      if (batched) {
        const size_t half = fleet.size() / 2;
        auto stream = clients[size_t(k)]->OpenActionBatchStream(session);
        auto send = [&](size_t part) {
          v1::RobotUpdateBatch batch;
          for (size_t i = part * half; i < (part + 1) * half; ++i) {
            *batch.add_updates() = fleet[i].Step(m, session, rng);
          }
          return stream->Send(batch);
        };
        send(0);
        send(1);
        v1::ActionBatch answer;
        for (size_t part = 0; absl::Now() - begin < window && stream->Read(answer);
             part = 1 - part) {
          for (int i = 0; i < answer.results_size(); ++i) {
            if (!answer.results(i).has_action()) {
              ++errors;
              continue;
            }
            fleet[part * half + size_t(i)].action =
                answer.results(i).action().decision().action();
            ++done;
          }
          if (errors.load() > 0 || !send(part)) break;
        }
        stream->Cancel();
        stream->Finish().IgnoreError();
        return;
      }
      auto stream = clients[size_t(k)]->OpenActionStream(session);
      for (Walker& w : fleet) stream->Send(w.Step(m, session, rng));
      v1::StreamActionsResponse r;
      for (size_t i = 0; absl::Now() - begin < window && stream->Read(r);
           i = (i + 1) % fleet.size()) {
        if (!r.has_action()) {
          ++errors;
          break;
        }
        fleet[i].action = r.action().decision().action();
        ++done;
        if (!stream->Send(fleet[i].Step(m, session, rng))) break;
      }
      stream->Cancel();
      stream->Finish().IgnoreError();
    });
  }
  for (std::thread& t : threads) t.join();
  const double seconds = absl::ToDoubleSeconds(absl::Now() - begin);
  double cpu = -cpu_before;
  for (auto& r : (*cluster)->replicas()) {
    cpu += CpuSeconds(r->pid());
    auto direct = r->Connect();
    absl::StatusOr<v1::ServerStatus> s =
        direct.ok() ? (*direct)->GetServerStatus()
                    : absl::StatusOr<v1::ServerStatus>(direct.status());
    held.push_back(s.ok() ? int(s->sessions()) : -1);
  }
  const double rate = double(done.load()) / seconds;
  std::string spread;
  for (int h : held) absl::StrAppend(&spread, spread.empty() ? "" : "/", h);
  std::printf(
      "  %d replica(s), %s: %8.0f updates/s (%d sessions x %d robots, one stream "
      "each%s); "
      "sessions held (created or adopted) per replica %s; replicas' CPU %.2f s\n",
      replicas, batched ? "batched" : "one update per message", rate, kSessions,
      kRobotsPerSession, errors.load() > 0 ? ", errors" : "", spread.c_str(), cpu);
  return rate;
}

// Seconds from kill -9 of the serving replica to the first successful action after
// the client reconnects through the proxy and resumes from GetRobot.
double FailoverSeconds(int trial) {
  absl::StatusOr<std::unique_ptr<LocalCluster>> cluster = LocalCluster::Start(3);
  if (!cluster.ok()) {
    std::printf("  trial %d: %s\n", trial, cluster.status().ToString().c_str());
    return -1;
  }
  const mdp::Mdp m = RunningExample();
  auto client = client::Client::Connect((*cluster)->ProxyOptions()).value();
  auto made = MakeFleet(*client, m, 8, "robot-");
  if (!made.ok()) return -1;
  auto& [session, fleet] = *made;
  std::mt19937_64 rng{uint64_t(trial)};
  std::atomic<uint64_t> acknowledged{0};
  std::atomic<bool> killed{false};
  absl::Time kill_time;
  absl::Time first_after_kill = absl::InfinitePast();
  int reconnects = 0;  // only after the kill: nothing else breaks the stream
  std::thread robots([&] {
    auto stream = client->OpenActionStream(session);
    std::vector<v1::RobotUpdate> pending;
    const absl::Time deadline = absl::Now() + absl::Seconds(30);
    while (absl::Now() < deadline) {
      bool broken = false;
      pending.clear();
      for (Walker& w : fleet) {
        pending.push_back(w.Step(m, session, rng));
        if (!stream->Send(pending.back())) {
          broken = true;
          break;
        }
      }
      for (size_t i = 0; i < fleet.size() && !broken; ++i) {
        v1::StreamActionsResponse r;
        if (!stream->Read(r) || !r.has_action()) {
          broken = true;
          break;
        }
        fleet[i].action = r.action().decision().action();
        ++acknowledged;
        // Answers already on their way when the replica died do not count: the
        // first answer on a stream opened after the kill does.
        if (killed && reconnects > 0) {
          first_after_kill = absl::Now();
          return;
        }
      }
      if (!broken) continue;
      // Reconnect through the proxy and resume each robot from its stored seq.
      ++reconnects;
      stream->Cancel();
      stream->Finish().IgnoreError();
      for (Walker& w : fleet) {
        absl::StatusOr<v1::Robot> r = client->GetRobot(session, w.id);
        for (int retry = 0; !r.ok() && retry < 200; ++retry) {
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
          r = client->GetRobot(session, w.id);
        }
        if (!r.ok()) return;
        w.seq = r->seq();
        w.state = mdp::ParseState(m, r->decision().state()).value_or(w.state);
        w.action = r->decision().action();
      }
      stream = client->OpenActionStream(session);
    }
  });
  while (acknowledged.load() < 200) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const int victim = (*cluster)->ReplicaServingStreams();
  kill_time = absl::Now();
  killed = true;
  (*cluster)->replicas()[size_t(std::max(victim, 0))]->Signal(SIGKILL);
  robots.join();
  (*cluster)->replicas()[size_t(std::max(victim, 0))]->Wait().IgnoreError();
  if (first_after_kill == absl::InfinitePast()) {
    std::printf("  trial %d: no action after the kill within 30 s\n", trial);
    return -1;
  }
  const double seconds = absl::ToDoubleSeconds(first_after_kill - kill_time);
  std::printf("  trial %d: %7.1f ms from kill -9 to the first action (%d reconnect%s)\n",
              trial, seconds * 1e3, reconnects, reconnects == 1 ? "" : "s");
  return seconds;
}

}  // namespace
}  // namespace opportune::bench

int main() {
  using namespace opportune::bench;  // NOLINT(google-build-using-namespace): a main
  std::printf("Through nginx to replicas on one Redis (all on this machine, %u cores)\n",
              std::thread::hardware_concurrency());
  for (bool batched : {false, true}) {
    const double one = Throughput(1, batched);
    const double three = Throughput(3, batched);
    if (one > 0) {
      std::printf("  scaling ratio 3 : 1 replicas%s = %.2f\n",
                  batched ? " (batched)" : "", three / one);
    }
  }
  std::vector<double> times;
  for (int trial = 1; trial <= 5; ++trial) {
    const double t = FailoverSeconds(trial);
    if (t >= 0) times.push_back(t);
  }
  if (!times.empty()) {
    std::sort(times.begin(), times.end());
    std::printf("  failover time: median %.1f ms, worst %.1f ms (%zu trials)\n",
                times[times.size() / 2] * 1e3, times.back() * 1e3, times.size());
  }
  return 0;
}
