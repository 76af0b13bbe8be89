// One memory budget for the whole process: what every solve and every plan it keeps
// (in a session or in the plan cache) takes is reserved here first, so that the sum
// of per-session limits can never exceed what the machine has. A solve that does not
// fit is refused with RESOURCE_EXHAUSTED saying what it needs and what is free,
// instead of the process dying of std::bad_alloc or the kernel's OOM killer.
//
// The default is derived from the machine (DefaultMemoryBudgetBytes): the smallest of
// 3/4 of physical memory, 3/4 of the cgroup's limit (a container's memory limit) and
// 1/4 of the address space limit (ulimit -v), each less the solver's cache of freed
// blocks: head-room for what the budget does not count (gRPC's buffers, threads'
// stacks, the allocator's slack).
#ifndef OPPORTUNE_SERVER_MEMORY_BUDGET_H_
#define OPPORTUNE_SERVER_MEMORY_BUDGET_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

class MemoryBudget;

// Bytes held from a budget until the lease is destroyed (movable, not copyable). A
// lease may outlive its budget (a plan a caller still holds at shutdown): it holds the
// budget's count, not the budget.
class MemoryLease {
 public:
  MemoryLease() = default;
  MemoryLease(MemoryLease&& other) noexcept;
  MemoryLease& operator=(MemoryLease&& other) noexcept;
  MemoryLease(const MemoryLease&) = delete;
  MemoryLease& operator=(const MemoryLease&) = delete;
  ~MemoryLease() { Release(); }

  uint64_t bytes() const { return bytes_; }
  // Gives back what is above `bytes` (a solve's peak, once it only holds its plan).
  void ShrinkTo(uint64_t bytes);
  void Release();

 private:
  friend class MemoryBudget;
  MemoryLease(std::shared_ptr<std::atomic<uint64_t>> used, uint64_t bytes)
      : used_(std::move(used)), bytes_(bytes) {}
  std::shared_ptr<std::atomic<uint64_t>> used_;
  uint64_t bytes_ = 0;
};

class MemoryBudget {
 public:
  explicit MemoryBudget(uint64_t total_bytes) : total_(total_bytes) {}

  // `bytes` reserved, or RESOURCE_EXHAUSTED (reason MEMORY_BUDGET) naming `what`, what
  // it needs, what is in use and what would fit.
  absl::StatusOr<MemoryLease> Reserve(uint64_t bytes, absl::string_view what);

  uint64_t total() const { return total_; }
  uint64_t used() const { return used_->load(); }
  uint64_t available() const {
    const uint64_t u = used();
    return u >= total_ ? 0 : total_ - u;
  }

 private:
  const uint64_t total_;
  const std::shared_ptr<std::atomic<uint64_t>> used_ =
      std::make_shared<std::atomic<uint64_t>>(0);
};

// What the machine gives this process, with head-room (see above); `why` says which
// limit decided, for the start-up log.
uint64_t DefaultMemoryBudgetBytes(std::string* why = nullptr);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_MEMORY_BUDGET_H_
