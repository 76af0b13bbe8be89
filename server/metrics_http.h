// A minimal HTTP/1.0 endpoint for Prometheus scrapes: GET /metrics answers with the
// text the render function gives; anything else is 404. One thread, one connection
// at a time, short timeouts: scrapes are rare and small, and a slow client must not
// hold the server.
#ifndef OPPORTUNE_SERVER_METRICS_HTTP_H_
#define OPPORTUNE_SERVER_METRICS_HTTP_H_

#include <atomic>
#include <functional>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace opportune::server {

class MetricsHttpServer {
 public:
  explicit MetricsHttpServer(std::function<std::string()> render);
  ~MetricsHttpServer();  // stops
  MetricsHttpServer(const MetricsHttpServer&) = delete;
  MetricsHttpServer& operator=(const MetricsHttpServer&) = delete;

  // Listens on host:port (port 0: any free port); returns the bound port.
  absl::StatusOr<int> Start(const std::string& host, int port);
  void Stop();

 private:
  void Serve();
  void Answer(int connection);

  std::function<std::string()> render_;
  int listener_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_METRICS_HTTP_H_
