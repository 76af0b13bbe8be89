#include "tests/server/durable_redis.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tests/server/server_process.h"

namespace opportune::testing {

absl::StatusOr<std::unique_ptr<DurableRedis>> DurableRedis::Start(const std::string& dir,
                                                                  int port) {
  std::unique_ptr<DurableRedis> r(new DurableRedis());
  r->dir_ = dir;
  r->port_ = port != 0 ? port : FreePort();
  mkdir(dir.c_str(), 0700);
  if (absl::Status s = r->Launch(); !s.ok()) return s;
  return r;
}

DurableRedis::~DurableRedis() {
  if (pid_ <= 0) return;
  kill(pid_, SIGCONT);  // a stopped process dies of SIGKILL too; this is for clarity
  kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
}

std::string DurableRedis::url() const {
  return absl::StrCat("redis://127.0.0.1:", port_);
}

absl::Status DurableRedis::Launch() {
  // Every write on disk before Redis answers it; no snapshots besides.
  const std::vector<std::pair<std::string, std::string>> flags = {
      {"--port", absl::StrCat(port_)},
      {"--bind", "127.0.0.1"},
      {"--dir", dir_},
      {"--save", ""},
      {"--appendonly", "yes"},
      {"--appendfsync", "always"},
      {"--logfile", dir_ + "/redis.log"}};
  std::vector<std::string> argv = {"redis-server"};
  for (const auto& [flag, value] : flags) {
    argv.push_back(flag);
    argv.push_back(value);
  }
  std::vector<char*> c;
  for (std::string& a : argv) c.push_back(a.data());
  c.push_back(nullptr);
  pid_ = fork();
  if (pid_ < 0) return absl::InternalError("fork failed");
  if (pid_ == 0) {  // only async-signal-safe calls until exec
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, STDOUT_FILENO);
    dup2(null, STDERR_FILENO);
    execvp(c[0], c.data());
    _exit(127);
  }
  for (int i = 0; i < 200; ++i) {  // 10 s
    if (Answers(200)) return absl::OkStatus();
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return absl::InternalError(
          absl::StrCat("redis-server exited at start (see ", dir_, "/redis.log)"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return absl::DeadlineExceededError(
      absl::StrCat("redis-server did not answer PING on port ", port_, " within 10 s"));
}

absl::Status DurableRedis::Kill() {
  if (pid_ <= 0) return absl::FailedPreconditionError("redis-server is not running");
  kill(pid_, SIGKILL);
  for (int i = 0; i < 1000; ++i) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return absl::OkStatus();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return absl::DeadlineExceededError("redis-server did not die of SIGKILL within 5 s");
}

absl::Status DurableRedis::Restart() {
  if (pid_ > 0) return absl::FailedPreconditionError("redis-server is still running");
  return Launch();
}

void DurableRedis::Pause() {
  if (pid_ > 0) kill(pid_, SIGSTOP);
}

void DurableRedis::Resume() {
  if (pid_ > 0) kill(pid_, SIGCONT);
}

bool DurableRedis::Answers(int timeout_ms) const {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return false;
  timeval timeout{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof(timeout));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port_));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  bool pong = false;
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0) {
    const std::string ping = "PING\r\n";
    if (send(fd, ping.data(), ping.size(), MSG_NOSIGNAL) == ssize_t(ping.size())) {
      char buffer[64];
      const ssize_t n = read(fd, buffer, sizeof(buffer));
      pong = n >= 5 && std::string(buffer, 5) == "+PONG";
    }
  }
  close(fd);
  return pong;
}

}  // namespace opportune::testing
