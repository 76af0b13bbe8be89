// opportune-server: the planning service (proto/opportune/v1/opportune.proto).
//
// Every flag has an environment override (OPPORTUNE_<FLAG>, e.g. OPPORTUNE_LISTEN);
// a flag given on the command line wins. SIGTERM and SIGINT drain (DrainThenStop).
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <system_error>
#include <thread>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "core/util/text_file.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/resource_quota.h"
#include "server/memory_budget.h"
#include "server/metrics_http.h"
#include "server/planner_service.h"
#include "server/session_manager.h"
#include "server/session_store.h"
#include "server/tenants.h"
#include "server/undecodable_request.h"
#include "spdlog/pattern_formatter.h"
#include "spdlog/sinks/stdout_sinks.h"
#include "spdlog/spdlog.h"

namespace {

using opportune::server::Metrics;
using opportune::server::MetricsHttpServer;
using opportune::server::PlannerService;
using opportune::server::ServerLimits;
using opportune::server::SessionManager;
using opportune::server::Tenants;

struct Flags {
  std::string listen = "127.0.0.1:50051";
  std::string port_file;
  std::string store = "sqlite:opportune-sessions.db";
  std::string tokens;
  std::string tls_cert;
  std::string tls_key;
  std::string tls_client_ca;
  std::string metrics_listen = "127.0.0.1:9464";
  uint64_t max_model_mb = 512;
  uint64_t max_model_memory_mb = 8192;
  uint64_t max_product_states = uint64_t{1} << 27;
  uint64_t max_solve_memory_mb = 12288;
  uint64_t max_memory_mb = 0;
  uint64_t max_sessions = 1000;
  uint64_t max_robots = 100000;
  uint64_t max_batch_updates = 1024;
  uint64_t automaton_cache_mb = 256;
  uint64_t plan_cache_mb = 8192;
  int max_message_mb = 64;
  int keepalive_time_ms = 30000;
  int keepalive_timeout_ms = 10000;
  double drain_seconds = 10;
  double drain_linger_seconds = 1;
  double max_solve_seconds = 0;
  int solver_threads = 0;
  uint64_t max_streams = 50000;
  uint64_t max_streams_per_tenant = 0;
  double stream_idle_seconds = 600;
  int stream_workers = 0;
  int stream_group_updates = 32;
  int max_call_threads = 0;
  int64_t max_queued_calls = -1;
  std::string log_level = "info";
  bool log_json = false;
};

// The log message as a JSON string body (quotes, backslashes, control characters).
class JsonMessageFlag : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm& /*time*/,
              spdlog::memory_buf_t& dest) override {
    for (char c : std::string_view(msg.payload.data(), msg.payload.size())) {
      switch (c) {
        case '"':
          dest.append(std::string_view("\\\""));
          break;
        case '\\':
          dest.append(std::string_view("\\\\"));
          break;
        case '\n':
          dest.append(std::string_view("\\n"));
          break;
        default:
          if (static_cast<unsigned char>(c) < 0x20) {
            std::array<char, 8> buf{};
            std::snprintf(buf.data(), buf.size(), "\\u%04x", c);
            dest.append(std::string_view(buf.data()));
          } else {
            dest.push_back(c);
          }
      }
    }
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<JsonMessageFlag>();
  }
};

void SetUpLogging(const Flags& flags) {
  auto logger = spdlog::stderr_logger_mt("opportune");
  if (flags.log_json) {
    auto formatter =
        std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
    formatter->add_flag<JsonMessageFlag>('*').set_pattern(
        R"({"time":"%Y-%m-%dT%H:%M:%S.%fZ","level":"%l","message":"%*"})");
    logger->set_formatter(std::move(formatter));
  } else {
    logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
  }
  logger->set_level(spdlog::level::from_str(flags.log_level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

int Fail(const std::string& message) {
  spdlog::critical("{}", message);
  return 2;
}

void AddFlags(CLI::App& app, Flags& f) {
  auto env = [](CLI::Option* o, const char* name) { o->envname(name); };
  env(app.add_option("--listen", f.listen,
                     "gRPC address HOST:PORT (port 0: any free port)")
          ->capture_default_str(),
      "OPPORTUNE_LISTEN");
  env(app.add_option("--port-file", f.port_file,
                     "Write `grpc PORT` and `metrics PORT` lines here once listening"),
      "OPPORTUNE_PORT_FILE");
  env(app.add_option(
             "--store", f.store,
             "Session store: sqlite:PATH, redis://HOST:PORT[/DB] (shared by replicas) "
             "or memory")
          ->capture_default_str(),
      "OPPORTUNE_STORE");
  env(app.add_option(
          "--tokens", f.tokens,
          "Token file (`TOKEN TENANT` per line); without it, no authentication"),
      "OPPORTUNE_TOKENS");
  env(app.add_option("--tls-cert", f.tls_cert,
                     "Server certificate chain (PEM): enables TLS"),
      "OPPORTUNE_TLS_CERT");
  env(app.add_option("--tls-key", f.tls_key, "Server private key (PEM)"),
      "OPPORTUNE_TLS_KEY");
  env(app.add_option("--tls-client-ca", f.tls_client_ca,
                     "CA bundle (PEM) for client certificates: enables mutual TLS, "
                     "clients without a certificate it signed are refused"),
      "OPPORTUNE_TLS_CLIENT_CA");
  env(app.add_option("--metrics-listen", f.metrics_listen,
                     "Prometheus endpoint IPv4:PORT (GET /metrics); `off` disables")
          ->capture_default_str(),
      "OPPORTUNE_METRICS_LISTEN");
  env(app.add_option("--max-model-mb", f.max_model_mb,
                     "Largest model accepted (all files)")
          ->capture_default_str(),
      "OPPORTUNE_MAX_MODEL_MB");
  env(app.add_option("--max-model-memory-mb", f.max_model_memory_mb,
                     "Memory one parsed model may take (checked before it is built)")
          ->capture_default_str()
          ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 24)),
      "OPPORTUNE_MAX_MODEL_MEMORY_MB");
  env(app.add_option("--max-product-states", f.max_product_states,
                     "Largest product a session may build")
          ->capture_default_str(),
      "OPPORTUNE_MAX_PRODUCT_STATES");
  env(app.add_option("--max-solve-memory-mb", f.max_solve_memory_mb,
                     "Memory one solve may take at its peak (estimated and checked once "
                     "its product is built, before the per-node results)")
          ->capture_default_str()
          ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 24)),
      "OPPORTUNE_MAX_SOLVE_MEMORY_MB");
  env(app.add_option("--max-memory-mb", f.max_memory_mb,
                     "Memory of the whole process for solves and the plans sessions and "
                     "the plan cache keep; a solve that does not fit is refused "
                     "(0: 3/4 of physical or cgroup memory, 1/2 of ulimit -v, the "
                     "smallest)")
          ->capture_default_str()
          ->check(CLI::Range(uint64_t{0}, uint64_t{1} << 30)),
      "OPPORTUNE_MAX_MEMORY_MB");
  env(app.add_option("--max-sessions", f.max_sessions, "Sessions held at most")
          ->capture_default_str(),
      "OPPORTUNE_MAX_SESSIONS");
  env(app.add_option("--max-robots", f.max_robots, "Robots per session at most")
          ->capture_default_str(),
      "OPPORTUNE_MAX_ROBOTS");
  env(app.add_option("--max-batch-updates", f.max_batch_updates,
                     "Updates per StreamActionBatches message at most")
          ->capture_default_str(),
      "OPPORTUNE_MAX_BATCH_UPDATES");
  env(app.add_option("--automaton-cache-mb", f.automaton_cache_mb,
                     "Preference automata cache (shared by sessions)")
          ->capture_default_str(),
      "OPPORTUNE_AUTOMATON_CACHE_MB");
  env(app.add_option("--plan-cache-mb", f.plan_cache_mb,
                     "Solved products cache, by (model, specification, options)")
          ->capture_default_str(),
      "OPPORTUNE_PLAN_CACHE_MB");
  env(app.add_option("--solver-threads", f.solver_threads,
                     "Threads one solve uses for its independent parts (0: one per core)")
          ->capture_default_str()
          ->check(CLI::Range(0, 256)),
      "OPPORTUNE_SOLVER_THREADS");
  env(app.add_option("--max-streams", f.max_streams,
                     "Action streams open at once; beyond: RESOURCE_EXHAUSTED / "
                     "TOO_MANY_STREAMS")
          ->capture_default_str()
          ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 32)),
      "OPPORTUNE_MAX_STREAMS");
  env(app.add_option("--max-streams-per-tenant", f.max_streams_per_tenant,
                     "Action streams one tenant may hold open (0: --max-streams)")
          ->capture_default_str(),
      "OPPORTUNE_MAX_STREAMS_PER_TENANT");
  env(app.add_option("--stream-idle-seconds", f.stream_idle_seconds,
                     "End an action stream that sends no message for this long "
                     "(UNAVAILABLE / STREAM_IDLE); 0: never")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber),
      "OPPORTUNE_STREAM_IDLE_SECONDS");
  env(app.add_option("--stream-workers", f.stream_workers,
                     "Threads running the action streams' updates, shared by every "
                     "stream (0: two per core, 4 to 32)")
          ->capture_default_str()
          ->check(CLI::Range(0, 1024)),
      "OPPORTUNE_STREAM_WORKERS");
  env(app.add_option("--stream-group-updates", f.stream_group_updates,
                     "Updates of one StreamActions stream, arrived while its earlier "
                     "ones were decided, stored in one commit at most (1: one each)")
          ->capture_default_str()
          ->check(CLI::Range(1, 1024)),
      "OPPORTUNE_STREAM_GROUP_UPDATES");
  env(app.add_option(
             "--max-call-threads", f.max_call_threads,
             "Threads serving the unary calls at most, and as many for UploadBlob "
             "and CreateSession (0: eight per core, 16 to 256, within a quarter "
             "of the thread limit)")
          ->capture_default_str()
          ->check(CLI::Range(0, 65536)),
      "OPPORTUNE_MAX_CALL_THREADS");
  env(app.add_option("--max-queued-calls", f.max_queued_calls,
                     "Unary calls waiting for a call thread at most; beyond: "
                     "RESOURCE_EXHAUSTED / TOO_MANY_CALLS (-1: 64 per call thread)")
          ->capture_default_str()
          ->check(CLI::Range(int64_t(-1), int64_t(1) << 40)),
      "OPPORTUNE_MAX_QUEUED_CALLS");
  env(app.add_option("--max-message-mb", f.max_message_mb,
                     "Largest gRPC message (larger models: UploadBlob in chunks)")
          ->capture_default_str()
          ->check(CLI::Range(1, 1024)),
      "OPPORTUNE_MAX_MESSAGE_MB");
  env(app.add_option("--keepalive-time-ms", f.keepalive_time_ms,
                     "Ping idle connections this often")
          ->capture_default_str(),
      "OPPORTUNE_KEEPALIVE_TIME_MS");
  env(app.add_option("--keepalive-timeout-ms", f.keepalive_timeout_ms,
                     "Drop a connection whose ping is not answered in time")
          ->capture_default_str(),
      "OPPORTUNE_KEEPALIVE_TIMEOUT_MS");
  env(app.add_option("--drain-seconds", f.drain_seconds,
                     "On SIGTERM, how long running calls may go on")
          ->capture_default_str(),
      "OPPORTUNE_DRAIN_SECONDS");
  env(app.add_option("--max-solve-seconds", f.max_solve_seconds,
                     "Longest work of one call (solve, translation), whatever its "
                     "deadline; 0: the deadline alone")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber),
      "OPPORTUNE_MAX_SOLVE_SECONDS");
  env(app.add_option("--drain-linger-seconds", f.drain_linger_seconds,
                     "On SIGTERM, how long to keep answering DRAINING when no call "
                     "runs (at most --drain-seconds)")
          ->capture_default_str()
          ->check(CLI::NonNegativeNumber),
      "OPPORTUNE_DRAIN_LINGER_SECONDS");
  env(app.add_option("--log-level", f.log_level, "trace, debug, info, warn, error")
          ->capture_default_str()
          ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"})),
      "OPPORTUNE_LOG_LEVEL");
  env(app.add_flag("--log-json", f.log_json, "Logs as JSON lines"), "OPPORTUNE_LOG_JSON");
}

// Cores this process may run on (its CPU affinity: a container's cpuset).
int Cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// The most threads this process can have (0: no limit found): the pids limit of its
// cgroup and the cgroups above it (a container's --pids-limit), and its user's
// RLIMIT_NPROC unless it is root (the kernel does not hold root to it). Both count
// more than this process's threads, so this is an upper bound.
uint64_t ThreadLimit() {
  uint64_t limit = 0;
  auto lower = [&](uint64_t n) {
    if (n > 0 && (limit == 0 || n < limit)) limit = n;
  };
  rlimit nproc{};
  if (geteuid() != 0 && getrlimit(RLIMIT_NPROC, &nproc) == 0 &&
      nproc.rlim_cur != RLIM_INFINITY) {
    lower(uint64_t(nproc.rlim_cur));
  }
  std::ifstream cgroups("/proc/self/cgroup");
  std::string line;
  while (std::getline(cgroups, line)) {
    // cgroup v2 ("0::/PATH") or v1's pids controller ("N:pids:/PATH").
    std::string root;
    std::string path;
    if (line.rfind("0::", 0) == 0) {
      root = "/sys/fs/cgroup";
      path = line.substr(3);
    } else if (const size_t at = line.find(":pids:"); at != std::string::npos) {
      root = "/sys/fs/cgroup/pids";
      path = line.substr(at + 6);
    } else {
      continue;
    }
    for (;;) {
      std::ifstream max(root + path + "/pids.max");
      uint64_t n = 0;
      if (max >> n) lower(n);  // "max" reads as no number: no limit there
      if (path.empty() || path == "/") break;
      const size_t slash = path.rfind('/');
      path = slash == std::string::npos ? "" : path.substr(0, slash);
    }
  }
  return limit;
}

// Raises the soft limit of open files to the hard one: each client connection is a
// file descriptor, and a fleet connects robot by robot.
uint64_t RaiseOpenFileLimit() {
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) != 0) return 0;
  if (files.rlim_cur < files.rlim_max) {
    rlimit raised = files;
    raised.rlim_cur = files.rlim_max;
    if (setrlimit(RLIMIT_NOFILE, &raised) == 0) files = raised;
  }
  return uint64_t(files.rlim_cur);
}

// The drain: the listener stays open for the window, so that health probes see
// NOT_SERVING and new calls get UNAVAILABLE / DRAINING (retry elsewhere) rather than a
// refused connection, while running calls finish (long ones poll the drain and stop).
// Once none runs and `linger` seconds have passed (clients racing the signal), or the
// window ends, the server shuts down; calls still running then are cancelled, and a
// handler that does not return within a second more does not keep the process: the
// store has every acknowledged write, as after kill -9.
void DrainThenStop(opportune::server::PlannerService& service, grpc::Server& server,
                   double window_seconds, double linger_seconds,
                   absl::Notification& shutdown_began, absl::Notification& shut_down) {
  using Clock = std::chrono::steady_clock;
  const auto begin = Clock::now();
  const auto window_end =
      begin + std::chrono::milliseconds(int64_t(window_seconds * 1000));
  const auto linger_end =
      begin +
      std::chrono::milliseconds(int64_t(std::min(linger_seconds, window_seconds) * 1000));
  service.StartDraining();
  server.GetHealthCheckService()->SetServingStatus(false);
  while (Clock::now() < window_end &&
         (service.calls_in_flight() > 0 || Clock::now() < linger_end)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const int left = service.calls_in_flight();
  if (left > 0) spdlog::warn("drain window over: cancelling {} running calls", left);
  // The drain ends open streams itself: their clients must read those statuses before
  // the process closes its connections, or a client still sending meets a reset that
  // discards them (seen as "Broken pipe" without the DRAINING reason).
  const auto flushed =
      std::min(window_end, Clock::now() + std::chrono::milliseconds(250));
  if (left == 0) std::this_thread::sleep_until(flushed);
  // The watchdog (Main's) gives the cancelled calls a second.
  shutdown_began.Notify();
  server.Shutdown(std::chrono::system_clock::now());
  shut_down.Notify();
}

std::shared_ptr<grpc::ServerCredentials> Credentials(const Flags& f, std::string& error) {
  if (f.tls_cert.empty() && f.tls_key.empty()) {
    if (!f.tls_client_ca.empty())
      error = "--tls-client-ca needs --tls-cert and --tls-key";
    return grpc::InsecureServerCredentials();
  }
  std::string cert;
  std::string key;
  std::string ca;
  for (auto [path, text] : {std::pair{&f.tls_cert, &cert}, std::pair{&f.tls_key, &key},
                            std::pair{&f.tls_client_ca, &ca}}) {
    if (path->empty()) continue;
    if (absl::Status s = opportune::ReadTextFile(*path, *text); !s.ok()) {
      error = std::string(s.message());
      return nullptr;
    }
  }
  if (cert.empty() || key.empty()) {
    error = "TLS needs both --tls-cert and --tls-key";
    return nullptr;
  }
  grpc::SslServerCredentialsOptions options(
      ca.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                 : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  options.pem_root_certs = ca;
  options.pem_key_cert_pairs.push_back({key, cert});
  return grpc::SslServerCredentials(options);
}

int Main(int argc, char** argv) {
  CLI::App app(
      "opportune-server: opportunistic planning for robot fleets over gRPC "
      "(opportune.v1.Planner)");
  Flags flags;
  AddFlags(app, flags);
  CLI11_PARSE(app, argc, argv);
  SetUpLogging(flags);

  // Signals go to one thread that drains; block them everywhere else first.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  Tenants tenants;
  if (!flags.tokens.empty()) {
    absl::StatusOr<Tenants> t = Tenants::Load(flags.tokens);
    if (!t.ok()) return Fail(std::string(t.status().message()));
    tenants = *std::move(t);
  }
  std::string error;
  std::shared_ptr<grpc::ServerCredentials> credentials = Credentials(flags, error);
  if (!error.empty()) return Fail(error);

  absl::StatusOr<std::unique_ptr<opportune::server::SessionStore>> store =
      opportune::server::OpenSessionStore(flags.store);
  if (!store.ok()) return Fail(std::string(store.status().message()));
  Metrics metrics;
  ServerLimits limits;
  limits.max_model_bytes = flags.max_model_mb << 20;
  limits.max_model_memory_bytes = flags.max_model_memory_mb << 20;
  limits.max_product_states = flags.max_product_states;
  limits.max_solve_memory_bytes = flags.max_solve_memory_mb << 20;
  std::string budget_from = "--max-memory-mb";
  limits.memory_budget_bytes =
      flags.max_memory_mb != 0
          ? flags.max_memory_mb << 20
          : opportune::server::DefaultMemoryBudgetBytes(&budget_from);
  spdlog::info("memory budget {} MiB ({})", limits.memory_budget_bytes >> 20,
               budget_from);
  limits.max_sessions = flags.max_sessions;
  limits.max_robots_per_session = flags.max_robots;
  limits.max_batch_updates = flags.max_batch_updates;
  limits.automaton_cache_bytes = flags.automaton_cache_mb << 20;
  limits.plan_cache_bytes = flags.plan_cache_mb << 20;
  limits.solver_threads = flags.solver_threads;
  limits.max_solve_seconds = flags.max_solve_seconds;
  limits.max_message_bytes = uint64_t(flags.max_message_mb) << 20;
  absl::StatusOr<std::unique_ptr<SessionManager>> manager =
      SessionManager::Create(*std::move(store), limits, &metrics);
  if (!manager.ok()) return Fail(std::string(manager.status().message()));
  // Threads: the unary calls run on the call pool (where a burst queues, up to
  // --max-queued-calls), UploadBlob and CreateSession on gRPC's synchronous pool, and
  // the action streams, which hold no thread (the callback API), share a few
  // workers. All are bounded so that the process refuses calls (RESOURCE_EXHAUSTED)
  // instead of failing to start threads it needs under a container's pids limit: by
  // default a quarter of that limit for each pool of calls and an eighth for stream
  // workers, the rest left to solves and gRPC's own threads.
  const int cores = Cores();
  const uint64_t thread_limit = ThreadLimit();
  // Below this gRPC cannot start its own threads (it aborts on an assertion) or the
  // server cannot start its watchers: refused at once, saying why.
  constexpr uint64_t kMinThreads = 20;
  if (thread_limit > 0 && thread_limit < kMinThreads) {
    return Fail(absl::StrCat("the thread limit is ", thread_limit,
                             " (ulimit -u, or the cgroup's pids.max), below the ",
                             kMinThreads,
                             " threads the server needs to start; raise it"));
  }
  int call_threads = flags.max_call_threads;
  if (call_threads == 0) {
    call_threads = std::clamp(8 * cores, 16, 256);
    if (thread_limit > 0) {
      call_threads =
          int(std::max<uint64_t>(4, std::min<uint64_t>(call_threads, thread_limit / 4)));
    }
  }
  opportune::server::StreamOptions streams;
  streams.max_streams = flags.max_streams;
  streams.max_streams_per_tenant = flags.max_streams_per_tenant;
  streams.idle_seconds = flags.stream_idle_seconds;
  streams.workers = flags.stream_workers;
  streams.group_updates = flags.stream_group_updates;
  if (streams.workers == 0) {
    streams.workers = std::clamp(2 * cores, 4, 32);
    if (thread_limit > 0) {
      streams.workers = int(
          std::max<uint64_t>(2, std::min<uint64_t>(streams.workers, thread_limit / 8)));
    }
  }
  const uint64_t open_files = RaiseOpenFileLimit();
  opportune::server::CallPool::Options calls;
  calls.max_threads = call_threads;
  calls.max_queued = flags.max_queued_calls >= 0 ? size_t(flags.max_queued_calls)
                                                 : size_t(64) * size_t(call_threads);
  PlannerService service(manager->get(), &tenants, &metrics, streams, calls);
  service.set_max_work_seconds(flags.max_solve_seconds);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int grpc_port = 0;
  builder.AddListeningPort(flags.listen, credentials, &grpc_port);
  builder.RegisterService(&service);
  grpc::ResourceQuota quota("opportune-server");
  quota.SetMaxThreads(call_threads);
  builder.SetResourceQuota(quota);
  builder.SetSyncServerOption(grpc::ServerBuilder::NUM_CQS, 1);
  builder.SetSyncServerOption(grpc::ServerBuilder::MIN_POLLERS, 1);
  builder.SetSyncServerOption(grpc::ServerBuilder::MAX_POLLERS, 2);
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>>
      interceptors;
  interceptors.push_back(opportune::server::UndecodableRequestInterceptorFactory());
  builder.experimental().SetInterceptorCreators(std::move(interceptors));
  builder.SetMaxReceiveMessageSize(flags.max_message_mb << 20);
  builder.SetMaxSendMessageSize(flags.max_message_mb << 20);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, flags.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, flags.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || grpc_port == 0) {
    return Fail(absl::StrCat("cannot listen on ", flags.listen));
  }

  std::unique_ptr<MetricsHttpServer> metrics_http;
  int metrics_port = 0;
  if (!flags.metrics_listen.empty() && flags.metrics_listen != "off") {
    metrics_http = std::make_unique<MetricsHttpServer>([&] {
      const opportune::v1::ServerStatus s = (*manager)->Status();
      return metrics.Render({
          {"opportune_sessions", double(s.sessions())},
          {"opportune_robots", double(s.robots())},
          {"opportune_serving", service.draining() ? 0.0 : 1.0},
          {"opportune_open_streams", double(service.open_streams())},
          {"opportune_queued_calls", double(service.queued_calls())},
          {"opportune_automaton_cache_entries", double(s.automaton_cache().entries())},
          {"opportune_automaton_cache_hits", double(s.automaton_cache().hits())},
          {"opportune_automaton_cache_misses", double(s.automaton_cache().misses())},
          {"opportune_automaton_cache_bytes", double(s.automaton_cache().bytes())},
          {"opportune_plan_cache_entries", double(s.plan_cache().entries())},
          {"opportune_plan_cache_hits", double(s.plan_cache().hits())},
          {"opportune_plan_cache_misses", double(s.plan_cache().misses())},
          {"opportune_plan_cache_evictions", double(s.plan_cache().evictions())},
          {"opportune_plan_cache_bytes", double(s.plan_cache().bytes())},
      });
    });
    const size_t colon = flags.metrics_listen.rfind(':');
    int port = 0;
    if (colon == std::string::npos ||
        !absl::SimpleAtoi(flags.metrics_listen.substr(colon + 1), &port)) {
      return Fail(absl::StrCat("--metrics-listen `", flags.metrics_listen,
                               "`: expected IPv4:PORT"));
    }
    absl::StatusOr<int> bound =
        metrics_http->Start(flags.metrics_listen.substr(0, colon), port);
    if (!bound.ok()) return Fail(std::string(bound.status().message()));
    metrics_port = *bound;
  }
  if (!flags.port_file.empty()) {
    const std::string tmp = flags.port_file + ".tmp";
    std::ofstream(tmp) << "grpc " << grpc_port << "\nmetrics " << metrics_port << "\n";
    std::rename(tmp.c_str(), flags.port_file.c_str());  // readers see all or nothing
  }
  spdlog::info(
      "opportune-server {} listening on port {} ({}{}), metrics on port {}, store {}, "
      "{} sessions restored",
      OPPORTUNE_VERSION, grpc_port, flags.tls_cert.empty() ? "plaintext" : "TLS",
      flags.tls_client_ca.empty() ? "" : ", client certificates required", metrics_port,
      flags.store, (*manager)->num_sessions());
  spdlog::info(
      "{} cores{}: at most {} threads for calls ({} calls queued), {} stream workers; "
      "at most {} action streams ({} per tenant), {}; {} open files",
      cores, thread_limit > 0 ? absl::StrCat(", thread limit ", thread_limit) : "",
      call_threads, calls.max_queued, streams.workers, streams.max_streams,
      streams.max_streams_per_tenant > 0 ? streams.max_streams_per_tenant
                                         : streams.max_streams,
      streams.idle_seconds > 0
          ? absl::StrCat("idle ones ended after ", streams.idle_seconds, " s")
          : std::string("idle ones kept"),
      open_files);

  // Probes (Kubernetes' gRPC probe among them) ask for the service by name.
  server->GetHealthCheckService()->SetServingStatus(
      opportune::v1::Planner::service_full_name(), true);
  // A store that is no longer the one opened (a SQLite file deleted or replaced under
  // the server) refuses every write: health says so, and stays so until a restart.
  absl::Notification stopping;
  // Once the drain cancels what still runs, calls that do not return within a second
  // do not keep the process. Started now, as the drainer is: a server whose threads
  // ran out (a pids limit) must still be able to stop.
  absl::Notification shutdown_began;
  absl::Notification shut_down;
  std::thread store_watch;
  std::thread watchdog;
  std::thread drainer;
  try {
    store_watch = std::thread([&] {
      while (!stopping.WaitForNotificationWithTimeout(absl::Seconds(1))) {
        if (absl::Status s = (*manager)->CheckStore(); !s.ok()) {
          spdlog::error("store check failed, NOT_SERVING until restarted: {}",
                        std::string(s.message()));
          server->GetHealthCheckService()->SetServingStatus(false);
          return;
        }
      }
    });
    watchdog = std::thread([&] {
      shutdown_began.WaitForNotification();
      if (shut_down.WaitForNotificationWithTimeout(absl::Seconds(1))) return;
      spdlog::error(
          "calls did not return within a second of their cancellation: exiting");
      spdlog::shutdown();
      std::_Exit(0);
    });
    drainer = std::thread([&] {
      int signal = 0;
      sigwait(&signals, &signal);
      spdlog::info("signal {}: draining for at most {} s", signal, flags.drain_seconds);
      DrainThenStop(service, *server, flags.drain_seconds, flags.drain_linger_seconds,
                    shutdown_began, shut_down);
    });
  } catch (const std::system_error& e) {
    // Not the threads to serve safely (a thread or process limit): stop what started.
    stopping.Notify();
    shut_down.Notify();
    shutdown_began.Notify();
    if (store_watch.joinable()) store_watch.join();
    if (watchdog.joinable()) watchdog.join();
    server->Shutdown(std::chrono::system_clock::now());
    throw;
  }
  server->Wait();
  stopping.Notify();
  store_watch.join();
  drainer.join();
  watchdog.join();
  if (metrics_http != nullptr) metrics_http->Stop();
  spdlog::info("stopped");
  // What is destroyed from here on (gRPC's server among it) must not keep a stopped
  // server: a synchronous pool that could not start its threads (a pids limit) can
  // wait for them for ever. Everything acknowledged is in the store already.
  std::signal(SIGALRM, [](int) {
    static constexpr char kMessage[] =
        "opportune-server: teardown took over 5 s after stopping: exiting\n";
    [[maybe_unused]] const ssize_t n =
        write(STDERR_FILENO, kMessage, sizeof kMessage - 1);
    _exit(0);
  });
  alarm(5);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
#ifndef OPPORTUNE_SANITIZE
  // Abseil's lock-order graph costs a hash lookup per lock and unlock, on every
  // streamed update; the sanitizer builds that run the tests keep it.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
#endif
  // Errors are statuses; an exception here is an allocation failure or a bug, and gets
  // a message instead of an abort.
  try {
    return Main(argc, argv);
  } catch (const std::system_error& e) {
    // At start-up: the threads the server needs to serve at all (gRPC's, the call
    // pool's first, the stream workers) could not be started.
    std::fprintf(stderr,
                 "opportune-server: cannot start: %s (a thread or process limit: "
                 "ulimit -u, a container's pids limit; raise it, or lower "
                 "--stream-workers and --max-call-threads)\n",
                 e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "opportune-server: internal error: %s\n", e.what());
    return 1;
  }
}
