#include "tests/server/server_process.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <grp.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/util/text_file.h"
#include "gtest/gtest.h"
#include "tests/support/running_example.h"

namespace opportune::testing {

std::string MakeTempDir(const std::string& name) {
  const char* base = std::getenv("TEST_TMPDIR");
  std::string root = base != nullptr ? base : "/tmp";
  std::string dir =
      absl::StrCat(root, "/opportune-", name, "-", getpid(), "-",
                   std::chrono::steady_clock::now().time_since_epoch().count());
  mkdir(dir.c_str(), 0700);
  return dir;
}

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t n = sizeof(a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

bool WaitForPort(int port) {
  for (int i = 0; i < 200; ++i) {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    const bool up = connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
    close(fd);
    if (up) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

ChildProcess::ChildProcess(std::vector<std::string> argv) {
  std::vector<char*> c;
  for (std::string& a : argv) c.push_back(a.data());
  c.push_back(nullptr);
  pid_ = fork();
  if (pid_ == 0) {  // only async-signal-safe calls until exec
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, STDOUT_FILENO);
    dup2(null, STDERR_FILENO);
    execvp(c[0], c.data());
    _exit(127);
  }
}

ChildProcess::~ChildProcess() {
  if (pid_ <= 0) return;
  kill(pid_, SIGTERM);
  int status = 0;
  waitpid(pid_, &status, 0);
}

namespace {

// Threads of every process of user `uid` now (from /proc).
int ThreadsOfUser(uid_t uid) {
  int threads = 0;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/proc", error)) {
    std::ifstream in(entry.path() / "status");
    std::string line;
    bool mine = false;
    while (std::getline(in, line)) {
      if (line.rfind("Uid:", 0) == 0) {
        std::istringstream fields(line.substr(4));
        unsigned long real = 0;
        fields >> real;
        mine = real == uid;
      } else if (mine && line.rfind("Threads:", 0) == 0) {
        threads += std::atoi(line.c_str() + 8);
      }
    }
  }
  return threads;
}

}  // namespace

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(
    const std::string& dir, const std::vector<std::string>& args, int port,
    uint64_t address_space_bytes) {
  LaunchOptions launch;
  launch.address_space_bytes = address_space_bytes;
  return Start(dir, args, launch, port);
}

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(
    const std::string& dir, const std::vector<std::string>& args,
    const LaunchOptions& launch, int port) {
  std::unique_ptr<ServerProcess> p(new ServerProcess());
  const std::string port_file = dir + "/ports";
  std::remove(port_file.c_str());
  p->log_ = dir + "/server.log";
  std::vector<std::string> argv = {
      OPPORTUNE_SERVER_BINARY, absl::StrCat("--listen=127.0.0.1:", port),
      "--port-file=" + port_file, "--metrics-listen=127.0.0.1:0"};
  // Defaults a test can override: debug logs, and no linger after a drain (only the drain
  // tests need clients to race the signal; everyone else would wait a second per stop).
  auto given = [&](const char* flag) {
    for (const std::string& a : args)
      if (a.rfind(flag, 0) == 0) return true;
    return false;
  };
  if (!given("--log-level")) argv.push_back("--log-level=debug");
  if (!given("--drain-linger-seconds")) argv.push_back("--drain-linger-seconds=0");
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> c_argv;
  for (std::string& a : argv) c_argv.push_back(a.data());
  c_argv.push_back(nullptr);
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) env.emplace_back(*e);
  env.insert(env.end(), launch.env.begin(), launch.env.end());
  std::vector<char*> c_env;
  for (std::string& e : env) c_env.push_back(e.data());
  c_env.push_back(nullptr);
  // The user the server runs as, and its process limit.
  uid_t uid = getuid();
  gid_t gid = getgid();
  rlimit nproc{};
  if (launch.max_user_threads > 0) {
    if (geteuid() == 0) {
      // A user of its own, that no other process has: RLIMIT_NPROC counts every
      // thread of the user, so servers of tests running side by side as one user
      // (`nobody`) would spend each other's threads.
      const passwd* nobody = getpwnam("nobody");
      if (nobody == nullptr) return absl::FailedPreconditionError("no user `nobody`");
      static std::atomic<uint32_t> next_user{0};
      do {
        uid = uid_t(3'000'000 + (uint32_t(getpid()) % 10'000) * 100 + next_user++ % 100);
      } while (ThreadsOfUser(uid) != 0);
      gid = nobody->pw_gid;
      if (chown(dir.c_str(), uid, gid) != 0) {
        return absl::InternalError(absl::StrCat("cannot hand ", dir, " to user ", uid));
      }
    }
    nproc.rlim_cur = nproc.rlim_max =
        rlim_t(ThreadsOfUser(uid) + launch.max_user_threads);
  }
  const bool switch_user = uid != getuid();
  const int log_fd =
      open(p->log_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
  p->pid_ = fork();
  if (p->pid_ < 0) return absl::InternalError("fork failed");
  if (p->pid_ == 0) {  // only async-signal-safe calls until exec
    dup2(log_fd, STDERR_FILENO);
    if (launch.address_space_bytes > 0) {
      const rlimit limit{launch.address_space_bytes, launch.address_space_bytes};
      setrlimit(RLIMIT_AS, &limit);
    }
    if (launch.max_user_threads > 0 && setrlimit(RLIMIT_NPROC, &nproc) != 0) _exit(126);
    if (switch_user &&
        (setgroups(0, nullptr) != 0 || setgid(gid) != 0 || setuid(uid) != 0)) {
      _exit(126);
    }
    prctl(PR_SET_PDEATHSIG, SIGKILL);  // a crashed test leaves no server behind
    execve(c_argv[0], c_argv.data(), c_env.data());
    _exit(127);
  }
  close(log_fd);
  // Bounded wait for the port file (the server writes it once listening).
  for (int i = 0; i < 600; ++i) {
    std::ifstream in(port_file);
    std::string key;
    int value = 0;
    while (in >> key >> value) {
      if (key == "grpc") p->port_ = value;
      if (key == "metrics") p->metrics_port_ = value;
    }
    if (p->port_ != 0) return p;
    int status = 0;
    if (waitpid(p->pid_, &status, WNOHANG) == p->pid_) {
      p->reaped_ = true;
      std::string log;
      ReadTextFile(p->log_, log).IgnoreError();
      return absl::InternalError(absl::StrCat("the server exited at start: ", log));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return absl::DeadlineExceededError("the server did not listen within 30 s");
}

ServerProcess::~ServerProcess() {
  if (!reaped_ && pid_ > 0) {
    Signal(SIGTERM);
    if (!Wait(15000).ok()) {
      ADD_FAILURE() << "the server did not drain within 15 s of SIGTERM";
      Signal(SIGKILL);
      Wait(5000).IgnoreError();
    }
  }
  // A sanitizer report in the server's log fails the test that ran it.
  std::string log;
  ReadTextFile(log_, log).IgnoreError();
  for (const char* marker : {"AddressSanitizer", "LeakSanitizer", "runtime error:"}) {
    const size_t at = log.find(marker);
    if (at != std::string::npos) {
      ADD_FAILURE() << "the server's log has a sanitizer report:\n"
                    << log.substr(at > 200 ? at - 200 : 0, 4000);
      break;
    }
  }
}

void ServerProcess::Signal(int signal) {
  if (!reaped_ && pid_ > 0) kill(pid_, signal);
}

absl::StatusOr<int> ServerProcess::Wait(int timeout_ms) {
  for (int waited = 0; waited <= timeout_ms; waited += 10) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      reaped_ = true;
      return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return absl::DeadlineExceededError("the server did not exit in time");
}

client::ClientOptions ServerProcess::ClientOptionsFor(const std::string& token) const {
  client::ClientOptions o;
  o.target = target();
  o.token = token;
  o.deadline = std::chrono::milliseconds(30000);
  o.session_deadline = std::chrono::milliseconds(120000);
  return o;
}

absl::StatusOr<std::unique_ptr<client::Client>> ServerProcess::Connect(
    const std::string& token) const {
  return client::Client::Connect(ClientOptionsFor(token));
}

absl::StatusOr<std::string> ServerProcess::ScrapeMetrics() const {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(metrics_port_));
  inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
  timeval timeout{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    close(fd);
    return absl::UnavailableError("cannot connect to the metrics endpoint");
  }
  const std::string request = "GET /metrics HTTP/1.0\r\n\r\n";
  if (send(fd, request.data(), request.size(), MSG_NOSIGNAL) < 0) {
    close(fd);
    return absl::UnavailableError("cannot send the metrics request");
  }
  std::string response;
  char buffer[4096];
  ssize_t n;
  while ((n = read(fd, buffer, sizeof(buffer))) > 0) response.append(buffer, size_t(n));
  close(fd);
  const size_t body = response.find("\r\n\r\n");
  if (response.rfind("HTTP/1.0 200", 0) != 0 || body == std::string::npos) {
    return absl::InternalError("bad metrics response: " + response.substr(0, 200));
  }
  return response.substr(body + 4);
}

v1::CreateSessionRequest RunningExampleRequest(const std::string& spec) {
  v1::CreateSessionRequest r;
  r.mutable_model()->mutable_gridworld()->set_inline_(ReadExample("cleaning-robot.grid"));
  r.mutable_specification()->set_text(ReadExample(spec));
  r.mutable_specification()->set_name(spec);
  r.set_display_name("running example");
  return r;
}

std::shared_ptr<const planning::Plan> RunningExamplePlan(const std::string& spec,
                                                         bool probabilities) {
  auto model = std::make_shared<const mdp::Mdp>(
      mdp::BuildGridworld(mdp::ParseGridworld(ReadExample("cleaning-robot.grid")).value())
          .value());
  planning::SolveOptions options;
  options.improvement_probabilities = probabilities;
  options.node_probabilities = probabilities;
  return SolveFromEverywhere(model, AutomatonOf(ReadExample(spec)).value(), options)
      .value();
}

}  // namespace opportune::testing
