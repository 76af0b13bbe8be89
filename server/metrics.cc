#include "server/metrics.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace opportune::server {

void Metrics::Histogram::Observe(double seconds) {
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) ++counts[i];  // cumulative, as Prometheus wants
  }
  ++count;
  sum += seconds;
}

void Metrics::CountRequest(absl::string_view method, absl::string_view code,
                           double seconds) {
  absl::MutexLock lock(&mu_);
  ++requests_[{std::string(method), std::string(code)}];
  latency_[std::string(method)].Observe(seconds);
}

void Metrics::CountStreamUpdate(absl::string_view code) {
  absl::MutexLock lock(&mu_);
  ++stream_updates_[std::string(code)];
}

void Metrics::ObserveSolve(double seconds, bool plan_cache_hit) {
  absl::MutexLock lock(&mu_);
  if (plan_cache_hit) {
    ++solves_from_cache_;
  } else {
    solve_.Observe(seconds);
  }
}

void Metrics::RenderHistogram(std::string& out, absl::string_view name,
                              absl::string_view labels, const Histogram& h) {
  const std::string sep = labels.empty() ? "" : ",";
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    absl::StrAppend(&out, name, "_bucket{", labels, sep, "le=\"",
                    absl::StrFormat("%g", kBuckets[i]), "\"} ", h.counts[i], "\n");
  }
  absl::StrAppend(&out, name, "_bucket{", labels, sep, "le=\"+Inf\"} ", h.count, "\n");
  const std::string braces = labels.empty() ? "" : absl::StrCat("{", labels, "}");
  absl::StrAppend(&out, name, "_sum", braces, " ", absl::StrFormat("%.9g", h.sum), "\n");
  absl::StrAppend(&out, name, "_count", braces, " ", h.count, "\n");
}

std::string Metrics::Render(const std::map<std::string, double>& gauges) const {
  std::string out;
  absl::MutexLock lock(&mu_);
  out +=
      "# HELP opportune_requests_total RPCs handled, by method and gRPC status code.\n"
      "# TYPE opportune_requests_total counter\n";
  for (const auto& [key, n] : requests_) {
    absl::StrAppend(&out, "opportune_requests_total{method=\"", key.first, "\",code=\"",
                    key.second, "\"} ", n, "\n");
  }
  out +=
      "# HELP opportune_request_seconds RPC latency (streams: whole stream), by "
      "method.\n# TYPE opportune_request_seconds histogram\n";
  for (const auto& [method, h] : latency_) {
    RenderHistogram(out, "opportune_request_seconds",
                    absl::StrCat("method=\"", method, "\""), h);
  }
  out +=
      "# HELP opportune_stream_updates_total Robot updates received on action streams, "
      "by result code.\n# TYPE opportune_stream_updates_total counter\n";
  for (const auto& [code, n] : stream_updates_) {
    absl::StrAppend(&out, "opportune_stream_updates_total{code=\"", code, "\"} ", n,
                    "\n");
  }
  out +=
      "# HELP opportune_solve_seconds Time to solve a session's product (cache misses "
      "only).\n# TYPE opportune_solve_seconds histogram\n";
  RenderHistogram(out, "opportune_solve_seconds", "", solve_);
  absl::StrAppend(&out,
                  "# HELP opportune_solves_from_cache_total Sessions whose solution came "
                  "from the plan cache.\n# TYPE opportune_solves_from_cache_total "
                  "counter\nopportune_solves_from_cache_total ",
                  solves_from_cache_, "\n");
  for (const auto& [name, value] : gauges) {
    absl::StrAppend(&out, "# TYPE ", name, " gauge\n", name, " ",
                    absl::StrFormat("%.17g", value), "\n");
  }
  return out;
}

}  // namespace opportune::server
