#include "server/memory_budget.h"

#include <sys/resource.h>

#include <fstream>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/util/huge_page_allocator.h"
#include "proto/status_details.h"

namespace opportune::server {
namespace {

std::string MiB(uint64_t bytes) { return absl::StrCat(bytes >> 20, " MiB"); }

// The first line of a file, "" if unreadable.
std::string FirstLine(const char* path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

uint64_t PhysicalBytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  uint64_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit) {
    if (key == "MemTotal:") return kib << 10;
  }
  return 0;
}

// cgroup v2's memory.max, else v1's limit; 0 when there is none.
uint64_t CgroupBytes() {
  for (const char* path :
       {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    uint64_t v = 0;
    if (absl::SimpleAtoi(FirstLine(path), &v) && v > 0 && v < (uint64_t{1} << 60)) {
      return v;
    }
  }
  return 0;
}

}  // namespace

MemoryLease::MemoryLease(MemoryLease&& other) noexcept
    : used_(std::move(other.used_)), bytes_(std::exchange(other.bytes_, 0)) {}

MemoryLease& MemoryLease::operator=(MemoryLease&& other) noexcept {
  if (this != &other) {
    Release();
    used_ = std::move(other.used_);
    bytes_ = std::exchange(other.bytes_, 0);
  }
  return *this;
}

void MemoryLease::ShrinkTo(uint64_t bytes) {
  if (used_ == nullptr || bytes >= bytes_) return;
  *used_ -= bytes_ - bytes;
  bytes_ = bytes;
}

void MemoryLease::Release() {
  if (used_ != nullptr) *used_ -= bytes_;
  used_.reset();
  bytes_ = 0;
}

absl::StatusOr<MemoryLease> MemoryBudget::Reserve(uint64_t bytes,
                                                  absl::string_view what) {
  uint64_t used = used_->load();
  while (true) {
    if (bytes > total_ || used > total_ - bytes) {
      return rpc::WithReason(
          absl::ResourceExhaustedError(absl::StrCat(
              what, " would take ", MiB(bytes), " and this server has ",
              MiB(used >= total_ ? 0 : total_ - used), " of its memory budget of ",
              MiB(total_), " free (--max-memory-mb); delete sessions or ask for less",
              bytes > total_ ? " (it does not fit even into an empty server)" : "")),
          "MEMORY_BUDGET",
          {{"needed_bytes", absl::StrCat(bytes)},
           {"available_bytes", absl::StrCat(used >= total_ ? 0 : total_ - used)},
           {"budget_bytes", absl::StrCat(total_)}});
    }
    if (used_->compare_exchange_weak(used, used + bytes))
      return MemoryLease(used_, bytes);
  }
}

uint64_t DefaultMemoryBudgetBytes(std::string* why) {
  // Three quarters of physical or cgroup memory; a quarter of an address-space limit,
  // which also counts what is reserved and never touched (threads' stacks, malloc's
  // arenas: a server with ten solved sessions measured 1.4 GB of address space for
  // 0.5 GB resident and 0.39 GB charged). The solver's cache of freed blocks is kept
  // out of either.
  uint64_t best = 0;
  std::string reason;
  auto consider = [&](uint64_t limit, uint64_t share_num, uint64_t share_den,
                      const char* name) {
    if (limit == 0) return;
    const uint64_t share = limit / share_den * share_num;
    const uint64_t v =
        share > 2 * kHugeBlockCacheBytes ? share - kHugeBlockCacheBytes : share / 2;
    if (best == 0 || v < best) {
      best = v;
      reason = absl::StrCat(share_num, "/", share_den, " of ", name, " (", MiB(limit),
                            ") less the solver's block cache");
    }
  };
  consider(PhysicalBytes(), 3, 4, "physical memory");
  consider(CgroupBytes(), 3, 4, "the cgroup's memory limit");
  rlimit as{};
  if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) {
    consider(as.rlim_cur, 1, 4, "the address space limit");
  }
  if (best == 0) {
    best = uint64_t{4} << 30;
    reason = "no limit found: 4 GiB";
  }
  if (why != nullptr) *why = reason;
  return best;
}

}  // namespace opportune::server
