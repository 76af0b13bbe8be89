// A memory-limited server (ulimit -v, as a container's limit would be) asked for more
// sessions than fit: it must refuse with RESOURCE_EXHAUSTED (MEMORY_BUDGET) and go on
// serving, never abort with std::bad_alloc or answer UNKNOWN. Its budget is derived
// from the limit (no --max-memory-mb given).
#include <signal.h>

#include <fstream>
#include <iostream>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/util/huge_page_allocator.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "tests/server/server_process.h"

namespace opportune::testing {
namespace {

// A gridworld with a battery, distinct per `i`, whose plan holds tens of MB.
v1::CreateSessionRequest LargeSession(int i) {
  std::string grid = absl::StrCat("size 40 40\nbattery ", 60 + i, "\ncost 1\n");
  absl::StrAppend(&grid, "region a 39,0\nregion b 5,20\nregion c 5,39\n",
                  "region d 30,39\nregion e 0,0\nregion f 39,30\nstart 20,5\n");
  for (int y = 1; y < 39; y += 4) absl::StrAppend(&grid, "stochastic 10,", y, " N S\n");
  v1::CreateSessionRequest r = RunningExampleRequest("po2.pref");
  r.mutable_model()->mutable_gridworld()->set_inline_(grid);
  return r;
}

TEST(MemoryLimitTest, ASessionThatDoesNotFitIsRefusedAndTheServerGoesOn) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space";
#endif
  const std::string dir = MakeTempDir("memory-limit");
  // The server's budget: a quarter of it less the solver's block cache (1 GiB).
  const uint64_t limit = uint64_t{6} << 30;
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--solver-threads=1"}, 0, limit);
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::unique_ptr<client::Client>> c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  absl::StatusOr<v1::ServerStatus> status = (*c)->GetServerStatus();
  ASSERT_TRUE(status.ok()) << status.status();
  EXPECT_EQ(status->memory_budget_bytes(), limit / 4 - kHugeBlockCacheBytes);

  std::vector<std::string> created;
  int refused = 0;
  for (int i = 0; i < 60 && refused == 0; ++i) {
    absl::StatusOr<v1::Session> s = (*c)->CreateSession(LargeSession(i));
    if (s.ok()) {
      created.push_back(s->id());
      continue;
    }
    ASSERT_EQ(s.status().code(), absl::StatusCode::kResourceExhausted)
        << "session " << i << ": " << s.status();
    EXPECT_EQ(rpc::ReasonOf(s.status()), "MEMORY_BUDGET") << s.status();
    ++refused;
  }
  EXPECT_EQ(refused, 1) << created.size() << " sessions fitted in " << (limit >> 20)
                        << " MiB of address space";
  EXPECT_GE(created.size(), 2u);
  // Still serving, within its budget; a deleted session makes room again.
  status = (*c)->GetServerStatus();
  ASSERT_TRUE(status.ok()) << status.status();
  EXPECT_LE(status->memory_used_bytes(), status->memory_budget_bytes());
  EXPECT_EQ(status->sessions(), created.size());
  ASSERT_TRUE((*c)->DeleteSession(created.front()).ok());
  ASSERT_TRUE((*c)->DeleteSession(created.back()).ok());
  absl::StatusOr<v1::Session> again = (*c)->CreateSession(LargeSession(99));
  EXPECT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(kill((*server)->pid(), 0), 0);  // alive
}

// The peak resident memory of a process so far (VmHWM), in bytes.
uint64_t PeakResidentBytes(pid_t pid) {
  std::ifstream status(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) << 10;
  }
  return 0;
}

// A product grows before its size is known: it may grow only as far as the free
// budget holds besides the model, and is refused while it grows. Before, it was
// built whole and only then refused: here the peak resident memory grew by 300 MiB
// for a budget of 32 (now by about 57: the model, the product up to the budget, the
// allocator's slack).
TEST(MemoryLimitTest, AProductTooLargeForTheBudgetIsRefusedWhileItGrows) {
  const std::string dir = MakeTempDir("product-budget");
  constexpr uint64_t kBudgetMiB = 32;
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start(dir, {"--store=memory", "--solver-threads=1",
                                 absl::StrCat("--max-memory-mb=", kBudgetMiB)});
  ASSERT_TRUE(server.ok()) << server.status();
  absl::StatusOr<std::unique_ptr<client::Client>> c = (*server)->Connect();
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->CreateSession(RunningExampleRequest()).ok());  // a small one fits
  const uint64_t before = PeakResidentBytes((*server)->pid());
  // Visiting regions in any order: the automaton tracks which were visited (2^6
  // states), so the product is many times the model.
  v1::CreateSessionRequest large = LargeSession(60);
  large.mutable_specification()->set_text(
      "outcome A = F a\noutcome B = F b\noutcome C = F c\noutcome D = F d\n"
      "outcome E = F e\noutcome G = F f\nB > A\nC > A\nD > B\nE > C\nG > E\n");
  absl::StatusOr<v1::Session> s = (*c)->CreateSession(large);
  const uint64_t after = PeakResidentBytes((*server)->pid());
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), absl::StatusCode::kResourceExhausted) << s.status();
  EXPECT_EQ(rpc::ReasonOf(s.status()), "MEMORY_BUDGET") << s.status();
  EXPECT_THAT(std::string(s.status().message()),
              ::testing::HasSubstr("the product grew past"));
  EXPECT_EQ(rpc::MetadataOf(s.status(), "budget_bytes"), absl::StrCat(kBudgetMiB << 20));
  std::cout << "peak resident memory " << (before >> 20) << " -> " << (after >> 20)
            << " MiB\n";
  // The model and the product up to the budget, with slack for the allocator: well
  // below what the whole product takes. (AddressSanitizer's redzones and quarantine
  // double what a process keeps resident: there the refusal is what is checked.)
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_LT(after - before, uint64_t{2} * (kBudgetMiB << 20));
#endif
  // Still serving; the small session is there.
  absl::StatusOr<v1::ServerStatus> status = (*c)->GetServerStatus();
  ASSERT_TRUE(status.ok()) << status.status();
  EXPECT_EQ(status->sessions(), 1u);
  EXPECT_LE(status->memory_used_bytes(), status->memory_budget_bytes());
}

}  // namespace
}  // namespace opportune::testing
