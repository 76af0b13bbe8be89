// Helpers shared by the table-printing benchmarks: best-of-n timing, the backward
// breadth-first pass every qualitative time is compared with, and resident memory
// read from /proc (peak resets through clear_refs, Linux >= 4.0).
#ifndef OPPORTUNE_BENCH_BENCH_UTIL_H_
#define OPPORTUNE_BENCH_BENCH_UTIL_H_

#include <malloc.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/mdp/mdp.h"
#include "core/planning/qualitative.h"
#include "core/util/bitset.h"

namespace opportune::bench {

// Seconds of the fastest of `runs` calls.
template <typename F>
double Best(F f, int runs = 3) {
  double best = 1e30;
  for (int i = 0; i < runs; ++i) {
    const absl::Time t = absl::Now();
    f();
    best = std::min(best, absl::ToDoubleSeconds(absl::Now() - t));
  }
  return best;
}

template <typename F>
double Seconds(F f) {
  const absl::Time t = absl::Now();
  f();
  return absl::ToDoubleSeconds(absl::Now() - t);
}

// One plain backward BFS from the target over all choices: the cost floor of any
// graph-based qualitative algorithm. Returns the number of states reached.
inline size_t BackwardPass(mdp::GraphView m, const planning::Predecessors& pred,
                           const Bitset& target) {
  Bitset seen(m.num_states());
  std::vector<mdp::StateIndex> queue;
  for (mdp::StateIndex s = 0; s < m.num_states(); ++s) {
    if (target.Test(s)) {
      seen.Set(s);
      queue.push_back(s);
    }
  }
  for (size_t h = 0; h < queue.size(); ++h) {
    for (const mdp::ChoiceIndex* c = pred.begin(queue[h]); c != pred.end(queue[h]); ++c) {
      const mdp::StateIndex s = m.state_of_choice(*c);
      if (!seen.Test(s)) {
        seen.Set(s);
        queue.push_back(s);
      }
    }
  }
  return queue.size();
}

// Resident memory in bytes from /proc/self/status ("VmRSS" or "VmHWM"), 0 if unknown.
inline size_t ProcStatusBytes(const char* field) {
  FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return 0;
  std::array<char, 256> line{};
  size_t kb = 0;
  const size_t n = std::strlen(field);
  while (std::fgets(line.data(), static_cast<int>(line.size()), f) != nullptr) {
    if (std::strncmp(line.data(), field, n) == 0 && line[n] == ':') {
      std::sscanf(line.data() + n + 1, "%zu", &kb);
    }
  }
  std::fclose(f);
  return kb * 1024;
}
inline size_t CurrentRss() { return ProcStatusBytes("VmRSS"); }
inline size_t PeakRss() { return ProcStatusBytes("VmHWM"); }
// Makes the peak equal the current resident size, so PeakRss() measures from here.
inline void ResetPeakRss() {
  if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {
    std::fputs("5", f);
    std::fclose(f);
  }
}

// First-touching memory costs about 3 s per GB on these virtual machines (page faults
// are slow under the hypervisor), more than most of the algorithms measured. Like a
// long-running server, keep freed memory in the heap for reuse instead of returning it
// to the kernel, so repeated runs measure the algorithms; the first build of each
// model still pays its page faults.
inline void KeepFreedMemory() {
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
}

// Runs one model in a child process, so that each measures its own resident memory
// from a fresh heap.
template <typename F>
inline int InChild(F f) {
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid == 0) {
    KeepFreedMemory();
    const int rc = f();
    std::fflush(stdout);
    _exit(rc);
  }
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return 1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

}  // namespace opportune::bench

#endif  // OPPORTUNE_BENCH_BENCH_UTIL_H_
