// Load generator for the planning service on loopback: the real server binary (SQLite
// store, the default configuration), driven by the C++ client. For the running example
// and a battery gridworld of about 10^6 states it reports session creation with and
// without a cache hit, on-demand action latency (p50, p99; sequential unary updates
// of robots that follow the server's advice, each persisted before it is answered),
// and stream throughput (updates per second, robots pipelined on one or two streams);
// for the running example also the same beside 10,000 open, idle streams (a fleet
// that keeps its streams), with the server's threads and memory.
// Not a test: nothing is asserted.
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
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

// Robots `prefix0`, `prefix1`, ... created at `start`.
std::vector<Walker> MakeWalkers(client::Client& client, const mdp::Mdp& m,
                                const std::string& session_id, mdp::StateIndex start,
                                const std::string& prefix, int n) {
  std::vector<Walker> walkers;
  for (int i = 0; i < n; ++i) {
    v1::CreateRobotRequest create;
    create.set_session_id(session_id);
    create.set_robot_id(absl::StrCat(prefix, i));
    create.set_state(m.StateName(start));
    absl::StatusOr<v1::Robot> r = client.CreateRobot(create);
    if (!r.ok()) continue;
    walkers.push_back({create.robot_id(), start, r->decision().action(), 0});
  }
  return walkers;
}

// On-demand latency: sequential unary updates of the walkers, in turn. False on an
// error (printed).
bool ReportOnDemand(client::Client& client, const mdp::Mdp& m,
                    const std::string& session_id, std::vector<Walker>& walkers) {
  std::mt19937_64 rng(1);
  std::vector<double> latencies;
  const int kUnary = 3000;
  for (int i = 0; i < kUnary; ++i) {
    Walker& w = walkers[size_t(i) % walkers.size()];
    const v1::GetActionRequest u = rpc::ActionRequestOf(w.Step(m, session_id, rng));
    const absl::Time start_call = absl::Now();
    absl::StatusOr<v1::ActionResponse> r = client.GetAction(u);
    latencies.push_back(absl::ToDoubleMicroseconds(absl::Now() - start_call));
    if (!r.ok()) {
      std::printf("  unary error: %s\n", r.status().ToString().c_str());
      return false;
    }
    w.action = r->decision().action();
  }
  double sum = 0;
  for (double l : latencies) sum += l;
  std::printf(
      "  on-demand action: p50 %6.0f us, p99 %6.0f us, mean %6.0f us (%d calls)\n",
      Percentile(latencies, 0.5), Percentile(latencies, 0.99),
      sum / double(latencies.size()), kUnary);
  return true;
}

// Stream throughput: `streams` streams of 64 robots each, pipelined (one update of
// each robot in flight), for 3 s.
void ReportStreams(client::Client& client, const mdp::Mdp& m,
                   const std::string& session_id, pid_t server_pid, int streams,
                   const std::string& prefix) {
  std::atomic<uint64_t> done{0};
  std::atomic<bool> failed{false};
  const absl::Duration window = absl::Seconds(3);
  const mdp::StateIndex start = m.initial_states().front();
  std::vector<std::thread> threads;
  threads.reserve(size_t(streams));
  const double cpu_before = CpuSeconds(server_pid);
  const double switches_before = ContextSwitches(server_pid);
  const absl::Time begin = absl::Now();
  for (int k = 0; k < streams; ++k) {
    threads.emplace_back([&, k] {
      std::vector<Walker> fleet = MakeWalkers(client, m, session_id, start,
                                              absl::StrCat(prefix, "-", k, "-"), 64);
      std::mt19937_64 local_rng(uint64_t(100 + k));
      auto stream = client.OpenActionStream(session_id);
      auto send = [&](Walker& w) {
        return stream->Send(w.Step(m, session_id, local_rng));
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
  const double server_cpu = CpuSeconds(server_pid) - cpu_before;
  const double switches = ContextSwitches(server_pid) - switches_before;
  std::printf(
      "  stream throughput: %8.0f updates/s with %d stream(s) of 64 robots%s; "
      "server CPU %.2f s for %llu updates = %.0f updates per server core-second, "
      "%.1f context switches per update\n",
      double(done.load()) / seconds, streams, failed ? " (errors)" : "", server_cpu,
      static_cast<unsigned long long>(done.load()),
      server_cpu > 0 ? double(done.load()) / server_cpu : 0.0,
      done.load() > 0 ? switches / double(done.load()) : 0.0);
}

// `status` field (VmRSS:, Threads:) of a process, as a number.
double ProcStatus(pid_t pid, const std::string& field) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field, 0) == 0) return std::atof(line.c_str() + field.size());
  }
  return 0;
}

// A fleet that keeps its streams open: `idle` streams over `connections` connections
// (each stream sends one update, answered, then nothing), and beside them the
// on-demand latency and one pipelined stream, as Run measures them.
void RunBesideIdleStreams(const Model& model, int idle, int connections) {
  const std::string dir = testing::MakeTempDir("bench-idle");
  auto server = ServerProcess::Start(
      dir, {"--store=sqlite:" + dir + "/store.db", "--log-level=warn"});
  if (!server.ok()) {
    std::printf("%s: %s\n", model.name.c_str(), server.status().ToString().c_str());
    return;
  }
  const pid_t pid = (*server)->pid();
  auto client = (*server)->Connect().value();
  const mdp::Mdp m =
      mdp::BuildGridworld(mdp::ParseGridworld(model.grid_text).value()).value();
  v1::CreateSessionRequest request;
  request.mutable_model()->mutable_gridworld()->set_inline_(model.grid_text);
  request.mutable_specification()->set_text(model.spec);
  absl::StatusOr<v1::Session> session = client->CreateSession(request);
  if (!session.ok()) {
    std::printf("%s: %s\n", model.name.c_str(), session.status().ToString().c_str());
    return;
  }
  const double threads_before = ProcStatus(pid, "Threads:");
  const double rss_before = ProcStatus(pid, "VmRSS:");
  struct IdleStream {
    grpc::ClientContext context;
    std::unique_ptr<grpc::ClientReaderWriter<v1::RobotUpdate, v1::StreamActionsResponse>>
        rw;
  };
  std::vector<std::unique_ptr<v1::Planner::Stub>> stubs;
  for (int c = 0; c < connections; ++c) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection each
    stubs.push_back(v1::Planner::NewStub(grpc::CreateCustomChannel(
        (*server)->target(), grpc::InsecureChannelCredentials(), args)));
  }
  std::vector<std::unique_ptr<IdleStream>> streams;
  streams.reserve(size_t(idle));
  int answered = 0;
  const absl::Time opening = absl::Now();
  for (int i = 0; i < idle; ++i) {
    auto s = std::make_unique<IdleStream>();
    s->context.set_deadline(std::chrono::system_clock::now() + std::chrono::hours(1));
    s->rw = stubs[size_t(i % connections)]->StreamActions(&s->context);
    v1::RobotUpdate update;  // names no robot: answered with its error, nothing stored
    update.set_session_id(session->id());
    v1::StreamActionsResponse answer;
    if (s->rw->Write(update) && s->rw->Read(&answer)) ++answered;
    streams.push_back(std::move(s));
  }
  const double open_seconds = absl::ToDoubleSeconds(absl::Now() - opening);
  absl::StatusOr<v1::ServerStatus> status = client->GetServerStatus();
  std::printf(
      "%s, beside %d idle streams on %d connections (%d answered, opened in %.1f s; "
      "server: %s open streams, threads %.0f -> %.0f, memory %.0f -> %.0f MiB)\n",
      model.name.c_str(), idle, connections, answered, open_seconds,
      status.ok() ? absl::StrCat(status->open_streams()).c_str() : "?", threads_before,
      ProcStatus(pid, "Threads:"), rss_before / 1024, ProcStatus(pid, "VmRSS:") / 1024);
  std::vector<Walker> walkers =
      MakeWalkers(*client, m, session->id(), m.initial_states().front(), "unary-", 16);
  if (ReportOnDemand(*client, m, session->id(), walkers)) {
    ReportStreams(*client, m, session->id(), pid, 1, "beside");
  }
  for (auto& s : streams) s->context.TryCancel();
  for (auto& s : streams) s->rw->Finish().IgnoreError();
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
    return MakeWalkers(*client, m, session->id(), start, prefix, n);
  };
  std::vector<Walker> walkers = make_walkers("unary-", 16);
  if (!ReportOnDemand(*client, m, session->id(), walkers)) return;
  for (int streams : {1, 2}) {
    ReportStreams(*client, m, session->id(), (*server)->pid(), streams,
                  absl::StrCat("stream", streams));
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
  // 10,000 sockets for the idle streams' connections and as many in the server.
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
    files.rlim_cur = files.rlim_max;
    setrlimit(RLIMIT_NOFILE, &files);
  }
  // OPPORTUNE_BENCH_ONLY=example, idle or battery: that case alone.
  const char* only_env = std::getenv("OPPORTUNE_BENCH_ONLY");
  const std::string only = only_env != nullptr ? only_env : "";
  const Model example{"running example, PO2", grid, po2, false};
  if (only.empty() || only == "example") opportune::bench::Run(example);
  if (only.empty() || only == "idle") {
    opportune::bench::RunBesideIdleStreams(example, 10000, 1000);
  }
  if (only.empty() || only == "battery") {
    opportune::bench::Run(
        {"battery-100 (10^6)", big,
         "outcome A = F a\noutcome B = F b\noutcome C = F c\nB > A\nC > A\n", true});
  }
  return 0;
}
