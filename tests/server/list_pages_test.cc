// Pages of the lists (server/list_pages.h) on their own, and a page of ListRobots on a
// shared store: what it loads is the page, not the session.
#include "server/list_pages.h"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/metrics.h"
#include "server/session_manager.h"
#include "tests/server/forwarding_store.h"
#include "tests/server/server_process.h"
#include "tests/support/never_stop.h"

namespace opportune::server {
namespace {

using testing::NeverStop;

// Expects `page` to be refused as a bad page token, with a bounded message.
void ExpectBadToken(const absl::StatusOr<PageRequest>& page, const std::string& what) {
  ASSERT_FALSE(page.ok()) << what;
  EXPECT_EQ(page.status().code(), absl::StatusCode::kInvalidArgument) << what;
  EXPECT_EQ(rpc::ReasonOf(page.status()), "BAD_PAGE_TOKEN") << what;
  EXPECT_EQ(rpc::FieldOf(page.status()), "page_token") << what;
  EXPECT_LE(page.status().message().size(), 400u) << what;
}

TEST(ListPagesTest, ATokenContinuesAfterItsIdInItsOwnListingOnly) {
  const std::string token = PageToken(Listing::kRobots, "s-1", "robot-7");
  absl::StatusOr<PageRequest> page = ReadPageRequest(10, token, Listing::kRobots, "s-1");
  ASSERT_TRUE(page.ok()) << page.status();
  EXPECT_EQ(page->after, "robot-7");
  EXPECT_EQ(page->max_items, 10u);
  // Unpadded base64url: it travels in URLs and JSON as it is.
  EXPECT_EQ(token.find_first_not_of(
                "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"),
            std::string::npos);

  ExpectBadToken(ReadPageRequest(10, token, Listing::kRobots, "s-2"), "another session");
  ExpectBadToken(ReadPageRequest(10, token, Listing::kSessions, ""),
                 "robots' to sessions");
  ExpectBadToken(ReadPageRequest(10, PageToken(Listing::kSessions, "", "s-1"),
                                 Listing::kRobots, "s-1"),
                 "sessions' to robots");
  absl::StatusOr<PageRequest> sessions = ReadPageRequest(
      0, PageToken(Listing::kSessions, "", "s-9"), Listing::kSessions, "");
  ASSERT_TRUE(sessions.ok()) << sessions.status();
  EXPECT_EQ(sessions->after, "s-9");
}

TEST(ListPagesTest, PageSizesDefaultAreCoercedToTheMaximumAndMayNotBeNegative) {
  const std::string token = PageToken(Listing::kSessions, "", "s-1");
  EXPECT_EQ(ReadPageRequest(0, token, Listing::kSessions, "")->max_items,
            size_t{kDefaultPageSize});
  EXPECT_EQ(ReadPageRequest(1, token, Listing::kSessions, "")->max_items, 1u);
  EXPECT_EQ(ReadPageRequest(kMaxPageSize + 1, "", Listing::kSessions, "")->max_items,
            size_t{kMaxPageSize});
  EXPECT_EQ(ReadPageRequest(1 << 30, token, Listing::kSessions, "")->max_items,
            size_t{kMaxPageSize});
  // An old client's request: no count limit (the message limit bounds it).
  absl::StatusOr<PageRequest> old = ReadPageRequest(0, "", Listing::kRobots, "s-1");
  ASSERT_TRUE(old.ok());
  EXPECT_EQ(old->max_items, std::numeric_limits<size_t>::max());
  EXPECT_EQ(old->after, "");
  for (int size : {-1, -1000, std::numeric_limits<int32_t>::min()}) {
    absl::StatusOr<PageRequest> bad = ReadPageRequest(size, "", Listing::kRobots, "s-1");
    ASSERT_FALSE(bad.ok()) << size;
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(rpc::ReasonOf(bad.status()), "BAD_PAGE_SIZE");
    EXPECT_EQ(rpc::FieldOf(bad.status()), "page_size");
  }
}

TEST(ListPagesTest, EveryDamagedTokenIsRefused) {
  const std::string token = PageToken(Listing::kRobots, "s-0123456789abcdef", "r-42");
  for (size_t n = 0; n < token.size(); ++n) {
    if (n == 0) continue;  // empty: the first page
    ExpectBadToken(
        ReadPageRequest(10, token.substr(0, n), Listing::kRobots, "s-0123456789abcdef"),
        absl::StrCat("truncated to ", n));
  }
  const std::string alphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  for (size_t i = 0; i < token.size(); ++i) {
    for (char c : {'A', 'z', '_'}) {
      if (token[i] == c) continue;
      std::string changed = token;
      changed[i] = c;
      ExpectBadToken(ReadPageRequest(10, changed, Listing::kRobots, "s-0123456789abcdef"),
                     absl::StrCat("character ", i, " changed to ", std::string(1, c)));
    }
  }
  std::string payload;
  ASSERT_TRUE(absl::WebSafeBase64Unescape(token, &payload));
  for (const std::string& bad :
       {std::string("garbage"), std::string("not a token at all"), token + "=",
        token + "==", token + "A", std::string("\xff\xfe"), std::string(600, 'A'),
        std::string(100000, '%'), absl::WebSafeBase64Escape("\x01\x02"),
        absl::Base64Escape(payload)}) {
    if (bad == token) continue;  // the standard alphabet may spell it the same
    ExpectBadToken(ReadPageRequest(10, bad, Listing::kRobots, "s-0123456789abcdef"),
                   absl::StrCat("`", bad.substr(0, 40), "`"));
  }
  ASSERT_TRUE(ReadPageRequest(10, token, Listing::kRobots, "s-0123456789abcdef").ok());
}

TEST(ListPagesTest, APageIsTheNextIdsInOrder) {
  std::vector<std::string> ids;
  for (int i = 0; i < 500; ++i) ids.push_back(absl::StrCat("r-", 1000 + i));
  std::vector<std::string> shuffled = ids;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937_64(7));
  PageRequest page;
  page.max_items = 64;
  std::vector<std::string> seen;
  int pages = 0;
  for (bool more = true; more; ++pages) {
    const std::vector<std::string> chosen = PageOfIds(shuffled, page, more);
    ASSERT_EQ(chosen.size(), more ? page.max_items : 500 % page.max_items);
    seen.insert(seen.end(), chosen.begin(), chosen.end());
    if (!chosen.empty()) page.after = chosen.back();
  }
  EXPECT_EQ(pages, 8);
  EXPECT_EQ(seen, ids);
  page.after = "";
  page.max_items = std::numeric_limits<size_t>::max();
  bool more = true;
  EXPECT_EQ(PageOfIds(shuffled, page, more), ids);
  EXPECT_FALSE(more);
}

TEST(ListPagesTest, TheBudgetCountsEachItemsTagAndLengthAndKeepsRoomForTheToken) {
  PageBudget budget(kPageTokenReserveBytes + 100);
  EXPECT_TRUE(budget.Take(48));  // 1 + 1 + 48
  EXPECT_TRUE(budget.Take(48));  // 100 in all
  EXPECT_FALSE(budget.Take(0));  // 2 more
  PageBudget lengths(kPageTokenReserveBytes + 1 + 2 + 200);
  EXPECT_FALSE(PageBudget(kPageTokenReserveBytes + 202).Take(200));  // a 2-byte length
  EXPECT_TRUE(lengths.Take(200));
  EXPECT_FALSE(PageBudget(kPageTokenReserveBytes).Take(0));
  EXPECT_FALSE(PageBudget(10).Take(0));
}

// A shared store (as Redis is) that counts what a listing loads.
class CountingSharedStore : public testing::ForwardingStore {
 public:
  std::atomic<int> robots_loaded{0};    // LoadRobot
  std::atomic<int> sessions_loaded{0};  // LoadRobotsOf: every robot of a session

  bool shared() const override { return true; }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                        absl::string_view robot_id) override {
    ++robots_loaded;
    return ForwardingStore::LoadRobot(session_id, robot_id);
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) override {
    ++sessions_loaded;
    return ForwardingStore::LoadRobotsOf(session_id);
  }
};

TEST(ListPagesTest, APageOfRobotsOnASharedStoreLoadsThePageNotTheSession) {
  auto owned = std::make_unique<CountingSharedStore>();
  CountingSharedStore* store = owned.get();
  Metrics metrics;
  auto manager =
      SessionManager::Create(std::move(owned), ServerLimits(), &metrics).value();
  const v1::Session session =
      manager->CreateSession("t", testing::RunningExampleRequest(), nullptr, NeverStop)
          .value();
  constexpr int kRobots = 300;
  for (int i = 0; i < kRobots; ++i) {
    v1::CreateRobotRequest create;
    create.set_session_id(session.id());
    create.set_robot_id(absl::StrCat("r-", 1000 + i));
    create.set_state("x=2,y=1,battery=4");
    ASSERT_TRUE(manager->CreateRobot("t", create, NeverStop).ok());
  }
  v1::ListRobotsRequest request;
  request.set_session_id(session.id());
  request.set_page_size(10);
  std::vector<std::string> listed;
  int pages = 0;
  do {
    store->robots_loaded = 0;
    store->sessions_loaded = 0;
    absl::StatusOr<v1::ListRobotsResponse> page = manager->ListRobots("t", request);
    ASSERT_TRUE(page.ok()) << page.status();
    ASSERT_LE(page->robots_size(), 10);
    EXPECT_EQ(store->sessions_loaded, 0) << "page " << pages;
    EXPECT_LE(store->robots_loaded, 2 * page->robots_size()) << "page " << pages;
    for (const v1::Robot& r : page->robots()) listed.push_back(r.robot_id());
    request.set_page_token(page->next_page_token());
    ++pages;
  } while (!request.page_token().empty());
  EXPECT_EQ(pages, kRobots / 10);
  ASSERT_EQ(listed.size(), size_t{kRobots});
  for (int i = 0; i < kRobots; ++i)
    EXPECT_EQ(listed[size_t(i)], absl::StrCat("r-", 1000 + i));
}

// With a small message limit: pages stop where the next robot would not fit, and a
// robot that alone does not fit is refused rather than sent over the limit.
TEST(ListPagesTest, PagesStopAtTheMessageLimitAndAnItemAboveItIsRefused) {
  v1::Robot probe;  // a robot's size as listed: measured on the first page below
  for (const bool tight : {false, true}) {
    ServerLimits limits;
    limits.max_message_bytes =
        tight ? kPageTokenReserveBytes + 100 : kPageTokenReserveBytes + 3 * 400;
    Metrics metrics;
    auto manager =
        SessionManager::Create(NewMemorySessionStore(), limits, &metrics).value();
    const v1::Session session =
        manager->CreateSession("t", testing::RunningExampleRequest(), nullptr, NeverStop)
            .value();
    for (int i = 0; i < 7; ++i) {
      v1::CreateRobotRequest create;
      create.set_session_id(session.id());
      create.set_robot_id(absl::StrCat("robot-", i));
      create.set_state("x=2,y=1,battery=4");
      ASSERT_TRUE(manager->CreateRobot("t", create, NeverStop).ok());
    }
    v1::ListRobotsRequest request;
    request.set_session_id(session.id());
    request.set_page_size(10);
    absl::StatusOr<v1::ListRobotsResponse> page = manager->ListRobots("t", request);
    if (tight) {
      ASSERT_GT(probe.ByteSizeLong(), 100u);
      EXPECT_EQ(page.status().code(), absl::StatusCode::kResourceExhausted);
      EXPECT_EQ(rpc::ReasonOf(page.status()), "RESPONSE_TOO_LARGE") << page.status();
      continue;
    }
    ASSERT_TRUE(page.ok()) << page.status();
    ASSERT_GT(page->robots_size(), 0);
    probe = page->robots(0);
    // Each robot takes its bytes and 2 more (tag, length): 3 fit in 3 * 400.
    ASSERT_LE(probe.ByteSizeLong() + 2, 400u);
    const int fit = static_cast<int>(3 * 400 / (probe.ByteSizeLong() + 2));
    std::vector<std::string> listed;
    for (;;) {
      EXPECT_LE(page->ByteSizeLong(), limits.max_message_bytes);
      EXPECT_LE(page->robots_size(), fit);
      for (const v1::Robot& r : page->robots()) listed.push_back(r.robot_id());
      if (page->next_page_token().empty()) break;
      EXPECT_EQ(page->robots_size(), std::min(fit, 10));
      request.set_page_token(page->next_page_token());
      page = manager->ListRobots("t", request);
      ASSERT_TRUE(page.ok()) << page.status();
    }
    EXPECT_EQ(listed.size(), 7u);
    EXPECT_TRUE(std::is_sorted(listed.begin(), listed.end()));
  }
}

}  // namespace
}  // namespace opportune::server
