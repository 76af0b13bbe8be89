// Load generator for the planning service on loopback: the real server binary (SQLite
// store, the default configuration), driven by the C++ client. For the running example
// and a battery gridworld of about 10^6 states it reports session creation with and
// without a cache hit, on-demand action latency (p50, p99; sequential unary updates
// of robots that follow the server's advice, each persisted before it is answered),
// and stream throughput (updates per second, robots pipelined on one or two streams).
// Not a test: nothing is asserted.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "bench/service_load.h"
#include "core/mdp/gridworld.h"
#include "proto/robot_update.h"
#include "tests/server/server_process.h"
#include "tests/support/gridworld_families.h"

namespace opportune::bench {
namespace {

using testing::ServerProcess;

struct Model {
  std::string name;
  std::string grid_text;
  std::string spec;
  bool from_initial;
};

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size())))];
}

void Run(const Model& model) {
  const std::string dir = testing::MakeTempDir("bench");
  // OPPORTUNE_BENCH_STORE=memory measures the service without persistence.
  const char* store = std::getenv("OPPORTUNE_BENCH_STORE");
  auto server = ServerProcess::Start(
      dir, {"--store=" +
                (store != nullptr ? std::string(store) : "sqlite:" + dir + "/store.db"),
            "--log-level=warn"});
  if (!server.ok()) {
    std::printf("%s: %s\n", model.name.c_str(), server.status().ToString().c_str());
    return;
  }
  auto client = (*server)->Connect().value();
  const mdp::Mdp m =
      mdp::BuildGridworld(mdp::ParseGridworld(model.grid_text).value()).value();
  v1::CreateSessionRequest request;
  request.mutable_model()->mutable_gridworld()->set_inline_(model.grid_text);
  request.mutable_specification()->set_text(model.spec);
  request.mutable_options()->set_plan_from_initial_states(model.from_initial);
  absl::Time t0 = absl::Now();
  absl::StatusOr<v1::Session> session = client->CreateSession(request);
  const double cold = absl::ToDoubleSeconds(absl::Now() - t0);
  if (!session.ok()) {
    std::printf("%s: %s\n", model.name.c_str(), session.status().ToString().c_str());
    return;
  }
  t0 = absl::Now();
  absl::StatusOr<v1::Session> warm_session = client->CreateSession(request);
  const double warm = absl::ToDoubleSeconds(absl::Now() - t0);
  request.mutable_specification()->set_text(model.spec + "\n# another session\n");
  request.mutable_options()->set_max_rank(7);  // another plan, the same automaton
  t0 = absl::Now();
  absl::StatusOr<v1::Session> automaton_only = client->CreateSession(request);
  const double automaton_hit = absl::ToDoubleSeconds(absl::Now() - t0);
  std::printf("%-22s model %9zu states, product %9llu states\n", model.name.c_str(),
              m.num_states(),
              static_cast<unsigned long long>(session->sizes().product_states()));
  std::printf(
      "  create session: %9.1f ms cold, %9.1f ms automaton cached, %7.2f ms fully "
      "cached (%s, %s)\n",
      cold * 1e3, automaton_hit * 1e3, warm * 1e3,
      warm_session.ok() && warm_session->plan_cache_hit() ? "plan hit" : "plan miss",
      automaton_only.ok() && automaton_only->automaton_cache_hit() ? "automaton hit"
                                                                   : "automaton miss");

  const mdp::StateIndex start = m.initial_states().front();
  auto make_walkers = [&](const std::string& prefix, int n) {
    std::vector<Walker> walkers;
    for (int i = 0; i < n; ++i) {
      v1::CreateRobotRequest create;
      create.set_session_id(session->id());
      create.set_robot_id(absl::StrCat(prefix, i));
      create.set_state(m.StateName(start));
      absl::StatusOr<v1::Robot> r = client->CreateRobot(create);
      if (!r.ok()) continue;
      walkers.push_back({create.robot_id(), start, r->decision().action(), 0});
    }
    return walkers;
  };
  auto next_update = [&](Walker& w, std::mt19937_64& rng, const std::string& session_id) {
    return rpc::ActionRequestOf(w.Step(m, session_id, rng));
  };

  // On-demand latency: sequential unary updates.
  std::vector<Walker> walkers = make_walkers("unary-", 16);
  std::mt19937_64 rng(1);
  std::vector<double> latencies;
  const int kUnary = 3000;
  for (int i = 0; i < kUnary; ++i) {
    Walker& w = walkers[size_t(i) % walkers.size()];
    const v1::GetActionRequest u = next_update(w, rng, session->id());
    const absl::Time start_call = absl::Now();
    absl::StatusOr<v1::ActionResponse> r = client->GetAction(u);
    latencies.push_back(absl::ToDoubleMicroseconds(absl::Now() - start_call));
    if (!r.ok()) {
      std::printf("  unary error: %s\n", r.status().ToString().c_str());
      return;
    }
    w.action = r->decision().action();
  }
  double sum = 0;
  for (double l : latencies) sum += l;
  std::printf(
      "  on-demand action: p50 %6.0f us, p99 %6.0f us, mean %6.0f us (%d calls)\n",
      Percentile(latencies, 0.5), Percentile(latencies, 0.99),
      sum / double(latencies.size()), kUnary);

  // Stream throughput: robots pipelined, one update of each in flight.
  for (int streams : {1, 2}) {
    std::atomic<uint64_t> done{0};
    std::atomic<bool> failed{false};
    const absl::Duration window = absl::Seconds(3);
    std::vector<std::thread> threads;
    threads.reserve(size_t(streams));
    const double cpu_before = CpuSeconds((*server)->pid());
    const absl::Time begin = absl::Now();
    for (int k = 0; k < streams; ++k) {
      threads.emplace_back([&, k] {
        std::vector<Walker> fleet =
            make_walkers(absl::StrCat("stream", streams, "-", k, "-"), 64);
        std::mt19937_64 local_rng(uint64_t(100 + k));
        auto stream = client->OpenActionStream(session->id());
        auto send = [&](Walker& w) {
          return stream->Send(w.Step(m, session->id(), local_rng));
        };
        for (Walker& w : fleet) send(w);
        size_t index = 0;
        v1::StreamActionsResponse r;
        while (absl::Now() - begin < window && stream->Read(r)) {
          if (!r.has_action()) {
            failed = true;
            std::printf("  stream error: %s\n", r.error().message().c_str());
            break;
          }
          ++done;
          Walker& w = fleet[index];  // answers come in the order sent
          index = (index + 1) % fleet.size();
          w.action = r.action().decision().action();
          if (!send(w)) break;
        }
        stream->Cancel();
        stream->Finish().IgnoreError();
      });
    }
    for (std::thread& t : threads) t.join();
    const double seconds = absl::ToDoubleSeconds(absl::Now() - begin);
    // The server's own cost, apart from the client sharing the machine: updates per
    // second of server CPU (what a core given to the server alone would sustain).
    const double server_cpu = CpuSeconds((*server)->pid()) - cpu_before;
    std::printf(
        "  stream throughput: %8.0f updates/s with %d stream(s) of 64 robots%s; "
        "server CPU %.2f s for %llu updates = %.0f updates per server core-second\n",
        double(done.load()) / seconds, streams, failed ? " (errors)" : "", server_cpu,
        static_cast<unsigned long long>(done.load()),
        server_cpu > 0 ? double(done.load()) / server_cpu : 0.0);
  }

  // Batched stream throughput: a fleet reporting in ticks, one message per tick of
  // kBatch robots, kInFlight ticks pipelined.
  {
    constexpr int kBatch = 64;
    constexpr int kInFlight = 4;
    std::vector<Walker> fleet = make_walkers("batch-", kBatch * kInFlight);
    std::mt19937_64 local_rng(7);
    auto stream = client->OpenActionBatchStream(session->id());
    auto send = [&](int tick) {
      v1::RobotUpdateBatch batch;
      for (int i = 0; i < kBatch; ++i) {
        *batch.add_updates() = fleet[size_t(tick) * size_t{kBatch} + size_t(i)].Step(
            m, session->id(), local_rng);
      }
      return stream->Send(batch);
    };
    for (int tick = 0; tick < kInFlight; ++tick) send(tick);
    uint64_t done = 0;
    bool failed = false;
    const double cpu_before = CpuSeconds((*server)->pid());
    const absl::Time begin = absl::Now();
    v1::ActionBatch answer;
    for (int tick = 0; absl::Now() - begin < absl::Seconds(3) && stream->Read(answer);
         tick = (tick + 1) % kInFlight) {
      for (int i = 0; i < answer.results_size(); ++i) {
        if (!answer.results(i).has_action()) {
          failed = true;
          continue;
        }
        fleet[size_t(tick) * size_t{kBatch} + size_t(i)].action =
            answer.results(i).action().decision().action();
        ++done;
      }
      if (failed || !send(tick)) break;
    }
    const double seconds = absl::ToDoubleSeconds(absl::Now() - begin);
    const double server_cpu = CpuSeconds((*server)->pid()) - cpu_before;
    stream->Cancel();
    stream->Finish().IgnoreError();
    std::printf(
        "  batched stream:    %8.0f updates/s, %d robots per message, %d in flight%s; "
        "server CPU %.2f s for %llu updates = %.0f updates per server core-second\n",
        double(done) / seconds, kBatch, kInFlight, failed ? " (errors)" : "", server_cpu,
        static_cast<unsigned long long>(done),
        server_cpu > 0 ? double(done) / server_cpu : 0.0);
  }
}

}  // namespace
}  // namespace opportune::bench

int main() {
  using opportune::bench::Model;
  const std::string po2 = opportune::testing::ReadExample("po2.pref");
  const std::string grid = opportune::testing::ReadExample("cleaning-robot.grid");
  const std::string big =
      opportune::mdp::GridworldToText(opportune::testing::WithBattery(100, 99));
  std::printf("Service on loopback (server and client on this machine, %u cores)\n",
              std::thread::hardware_concurrency());
  opportune::bench::Run({"running example, PO2", grid, po2, false});
  opportune::bench::Run(
      {"battery-100 (10^6)", big,
       "outcome A = F a\noutcome B = F b\noutcome C = F c\nB > A\nC > A\n", true});
  return 0;
}
