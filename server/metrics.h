// The service's Prometheus metrics, rendered in the text exposition format (0.0.4):
// requests by method and code, request latency histograms by method, solve times, and
// whatever gauges the caller adds at scrape time (sessions, robots, caches).
// Debian 12 has no prometheus-cpp; the format is small enough to write directly.
#ifndef OPPORTUNE_SERVER_METRICS_H_
#define OPPORTUNE_SERVER_METRICS_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace opportune::server {

class Metrics {
 public:
  // Upper bounds of the latency buckets, in seconds (plus +Inf).
  static constexpr std::array<double, 14> kBuckets = {
      0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01,
      0.025,  0.05,    0.1,    0.25,  1,      10,    60};

  void CountRequest(absl::string_view method, absl::string_view code, double seconds);
  void CountStreamUpdate(absl::string_view code);
  void ObserveSolve(double seconds, bool plan_cache_hit);

  // The exposition text; `gauges` are appended as `# TYPE name gauge` samples.
  std::string Render(const std::map<std::string, double>& gauges) const;

 private:
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> counts{};
    uint64_t count = 0;
    double sum = 0;
    void Observe(double seconds);
  };
  static void RenderHistogram(std::string& out, absl::string_view name,
                              absl::string_view labels, const Histogram& h);

  mutable absl::Mutex mu_;
  std::map<std::pair<std::string, std::string>, uint64_t> requests_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, Histogram> latency_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, uint64_t> stream_updates_ ABSL_GUARDED_BY(mu_);
  Histogram solve_ ABSL_GUARDED_BY(mu_);
  uint64_t solves_from_cache_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_METRICS_H_
