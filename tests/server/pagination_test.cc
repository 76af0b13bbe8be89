// ListSessions and ListRobots in pages (AIP-158) against the real server: a large
// session listed page by page is the whole session in id order, once; pages stay
// stable while robots come and go; sizes are coerced or refused; tokens that are not
// the listing's own are refused; and an old client's request (no page_size) for more
// than one message can carry gets what fits and a next_page_token, not a failure.
#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "tests/server/server_process.h"
#include "tests/server/suite_server.h"

namespace opportune::testing {
namespace {

using ::testing::HasSubstr;

// The server's message limit here (--max-message-mb): the large session's full
// listing is larger.
constexpr size_t kMessageLimit = size_t{1} << 20;
constexpr int kManyRobots = 3000;  // of 369 bytes each: 1.1 MB

// Robot ids of 128 bytes (the longest allowed), so that 3,000 robots take more than
// one message of 1 MiB.
std::string LongId(int i) {
  std::string id = absl::StrFormat("r-%05d-", i);
  id.resize(128, 'x');
  return id;
}

class PaginationTest : public SuiteServerTest<PaginationTest> {
 protected:
  static void SetUpTestSuite() {
    MakeSuiteDir("pagination");
    StartServer({"--store=memory", "--max-message-mb=1"});
    if (::testing::Test::HasFatalFailure()) return;
    absl::StatusOr<std::unique_ptr<client::Client>> c = server().Connect();
    ASSERT_TRUE(c.ok()) << c.status();
    absl::StatusOr<v1::Session> s = (*c)->CreateSession(RunningExampleRequest());
    ASSERT_TRUE(s.ok()) << s.status();
    many_ = new std::string(s->id());
    for (int i = 0; i < kManyRobots; ++i) {
      ASSERT_TRUE((*c)->CreateRobot(Robot(*many_, LongId(i))).ok()) << i;
    }
  }
  static void TearDownTestSuite() {
    delete many_;
    many_ = nullptr;
    SuiteServerTest::TearDownTestSuite();
  }
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(SuiteServerTest::SetUp());
    ASSERT_NE(many_, nullptr) << "the large session was not made";
    absl::StatusOr<std::unique_ptr<client::Client>> c = server().Connect();
    ASSERT_TRUE(c.ok()) << c.status();
    client_ = *std::move(c);
  }

  static v1::CreateRobotRequest Robot(const std::string& session, const std::string& id) {
    v1::CreateRobotRequest r;
    r.set_session_id(session);
    r.set_robot_id(id);
    r.set_state("x=2,y=1,battery=4");
    return r;
  }

  std::string NewSession() {
    absl::StatusOr<v1::Session> s = client_->CreateSession(RunningExampleRequest());
    EXPECT_TRUE(s.ok()) << s.status();
    return s.value_or(v1::Session()).id();
  }

  // A page of ListRobots, ASSERTed to succeed.
  v1::ListRobotsResponse Page(const std::string& session, int page_size,
                              const std::string& token) {
    absl::StatusOr<v1::ListRobotsResponse> page =
        client_->ListRobotsPage(session, page_size, token);
    EXPECT_TRUE(page.ok()) << page.status();
    return page.value_or(v1::ListRobotsResponse());
  }

  static inline std::string* many_ = nullptr;  // the session of kManyRobots robots
  std::unique_ptr<client::Client> client_;
};

void ExpectBadPageToken(const absl::Status& s, const std::string& what) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << what << ": " << s;
  EXPECT_EQ(rpc::ReasonOf(s), "BAD_PAGE_TOKEN") << what << ": " << s;
  EXPECT_EQ(rpc::FieldOf(s), "page_token") << what << ": " << s;
}

TEST_F(PaginationTest, ALargeSessionPageByPageIsEveryRobotInIdOrderOnce) {
  for (int page_size : {1000, 333, 7}) {
    std::vector<std::string> listed;
    std::string token;
    int pages = 0;
    do {
      const v1::ListRobotsResponse page = Page(*many_, page_size, token);
      ++pages;
      if (!page.next_page_token().empty()) {
        EXPECT_EQ(page.robots_size(), page_size) << "page " << pages;
      }
      for (const v1::Robot& r : page.robots()) listed.push_back(r.robot_id());
      ASSERT_NE(page.next_page_token(), token);
      token = page.next_page_token();
    } while (!token.empty() && pages <= kManyRobots);
    EXPECT_EQ(pages, (kManyRobots + page_size - 1) / page_size) << page_size;
    ASSERT_EQ(listed.size(), size_t{kManyRobots}) << page_size;
    for (int i = 0; i < kManyRobots; ++i) {
      ASSERT_EQ(listed[size_t(i)], LongId(i)) << page_size << ", robot " << i;
    }
  }
  // The client's ListRobots follows the pages.
  absl::StatusOr<std::vector<v1::Robot>> all = client_->ListRobots(*many_, 400);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), size_t{kManyRobots});
}

TEST_F(PaginationTest, AnOldRequestForMoreThanAMessageGetsWhatFitsAndAToken) {
  // As an old client sends it: no page_size, no token (fields it does not know).
  const v1::ListRobotsResponse first = Page(*many_, 0, "");
  ASSERT_GT(first.robots_size(), 0);
  EXPECT_LT(first.robots_size(), kManyRobots) << first.ByteSizeLong() << " bytes";
  EXPECT_LE(first.ByteSizeLong(), kMessageLimit);
  EXPECT_GT(first.robots_size(), 1000) << "not a page of the maximum: all that fits";
  ASSERT_FALSE(first.next_page_token().empty());
  // The rest, by following it: the whole session, once, and more than one message.
  size_t bytes = first.ByteSizeLong();
  std::vector<std::string> listed;
  for (const v1::Robot& r : first.robots()) listed.push_back(r.robot_id());
  std::string token = first.next_page_token();
  while (!token.empty()) {
    const v1::ListRobotsResponse page = Page(*many_, 0, token);  // the default size
    EXPECT_LE(page.robots_size(), 100);
    bytes += page.ByteSizeLong();
    for (const v1::Robot& r : page.robots()) listed.push_back(r.robot_id());
    ASSERT_NE(page.next_page_token(), token);
    token = page.next_page_token();
  }
  EXPECT_GT(bytes, kMessageLimit) << "the session must not fit in one message";
  ASSERT_EQ(listed.size(), size_t{kManyRobots});
  for (int i = 0; i < kManyRobots; ++i) ASSERT_EQ(listed[size_t(i)], LongId(i)) << i;
}

TEST_F(PaginationTest, PageSizesAboveTheMaximumAreCoercedNegativeOnesRefused) {
  const v1::ListRobotsResponse page = Page(*many_, 5000, "");
  EXPECT_EQ(page.robots_size(), 1000);
  EXPECT_FALSE(page.next_page_token().empty());
  const v1::ListRobotsResponse next = Page(*many_, 1 << 30, page.next_page_token());
  EXPECT_EQ(next.robots_size(), 1000);
  ASSERT_GT(next.robots_size(), 0);
  EXPECT_EQ(next.robots(0).robot_id(), LongId(1000));

  for (int size : {-1, -100}) {
    absl::StatusOr<v1::ListRobotsResponse> bad = client_->ListRobotsPage(*many_, size);
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument) << size;
    EXPECT_EQ(rpc::ReasonOf(bad.status()), "BAD_PAGE_SIZE") << bad.status();
    EXPECT_EQ(rpc::FieldOf(bad.status()), "page_size");
    absl::StatusOr<v1::ListSessionsResponse> sessions = client_->ListSessionsPage(size);
    EXPECT_EQ(rpc::ReasonOf(sessions.status()), "BAD_PAGE_SIZE") << sessions.status();
  }
}

TEST_F(PaginationTest, TokensOfAnotherListingOrDamagedOnesAreRefused) {
  const std::string other = NewSession();
  ASSERT_TRUE(client_->CreateRobot(Robot(other, "a")).ok());
  ASSERT_TRUE(client_->CreateRobot(Robot(other, "b")).ok());
  const std::string token = Page(*many_, 10, "").next_page_token();
  ASSERT_FALSE(token.empty());
  ASSERT_TRUE(client_->ListRobotsPage(*many_, 10, token).ok());

  ExpectBadPageToken(client_->ListRobotsPage(other, 10, token).status(),
                     "a token of another session");
  ExpectBadPageToken(client_->ListSessionsPage(10, token).status(),
                     "a ListRobots token to ListSessions");
  const std::string sessions_token =
      client_->ListSessionsPage(1).value_or(v1::ListSessionsResponse()).next_page_token();
  ASSERT_FALSE(sessions_token.empty()) << "two sessions at least";
  ExpectBadPageToken(client_->ListRobotsPage(*many_, 10, sessions_token).status(),
                     "a ListSessions token to ListRobots");
  ExpectBadPageToken(
      client_->ListRobotsPage(*many_, 10, token.substr(0, token.size() - 2)).status(),
      "a truncated token");
  ExpectBadPageToken(client_->ListRobotsPage(*many_, 10, "garbage").status(), "garbage");
  const std::string huge(100000, 'A');
  absl::Status s = client_->ListRobotsPage(*many_, 10, huge).status();
  ExpectBadPageToken(s, "100 kB");
  EXPECT_LE(s.message().size(), 1024u);
  EXPECT_THAT(std::string(s.message()), HasSubstr("page_token `AAAA"));
  s = client_->ListRobotsPage(*many_, 10, "\xff\xfe not UTF-8").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;  // refused either way
}

TEST_F(PaginationTest, RobotsAddedAndDeletedBetweenPagesNeitherRepeatNorHideOthers) {
  const std::string session = NewSession();
  auto id = [](int i) { return absl::StrFormat("r-%03d", i); };
  std::set<std::string> throughout;  // exist from the first page to the last
  for (int i = 0; i < 120; i += 2) {
    ASSERT_TRUE(client_->CreateRobot(Robot(session, id(i))).ok());
    throughout.insert(id(i));
  }
  std::vector<std::string> listed;
  std::set<std::string> added_behind, added_ahead, deleted_ahead;
  v1::ListRobotsResponse page = Page(session, 10, "");
  int pages = 0;
  for (;;) {
    for (const v1::Robot& r : page.robots()) listed.push_back(r.robot_id());
    if (page.next_page_token().empty() || ++pages > 100) break;
    // Between pages: robots added behind the cursor and ahead of it, robots deleted
    // that were listed and that were not yet.
    const int at = std::stoi(listed.back().substr(2));
    if (at >= 3) {
      ASSERT_TRUE(client_->CreateRobot(Robot(session, id(at - 3))).ok());
      added_behind.insert(id(at - 3));
    }
    if (at + 3 < 120) {
      ASSERT_TRUE(client_->CreateRobot(Robot(session, id(at + 3))).ok());
      added_ahead.insert(id(at + 3));
    }
    const std::string& done = listed[size_t(pages - 1)];  // listed, then deleted
    ASSERT_TRUE(client_->DeleteRobot(session, done).ok()) << done;
    throughout.erase(done);
    if (at + 10 < 120) {
      ASSERT_TRUE(client_->DeleteRobot(session, id(at + 10)).ok());
      throughout.erase(id(at + 10));
      deleted_ahead.insert(id(at + 10));
    }
    page = Page(session, 10, page.next_page_token());
  }
  EXPECT_TRUE(std::is_sorted(listed.begin(), listed.end()));
  EXPECT_EQ(std::adjacent_find(listed.begin(), listed.end()), listed.end())
      << "a robot listed twice";
  const std::set<std::string> seen(listed.begin(), listed.end());
  for (const std::string& r : throughout) EXPECT_EQ(seen.count(r), 1u) << r << " skipped";
  for (const std::string& r : added_ahead) EXPECT_EQ(seen.count(r), 1u) << r;
  for (const std::string& r : added_behind) EXPECT_EQ(seen.count(r), 0u) << r;
  for (const std::string& r : deleted_ahead) EXPECT_EQ(seen.count(r), 0u) << r;
  EXPECT_GE(pages, 5);  // changes between the six pages
}

TEST_F(PaginationTest, SessionsArePagedAsRobotsAre) {
  for (int i = 0; i < 3; ++i) NewSession();
  absl::StatusOr<v1::ListSessionsResponse> everything = client_->ListSessionsPage(0);
  ASSERT_TRUE(everything.ok()) << everything.status();
  EXPECT_TRUE(everything->next_page_token().empty());
  ASSERT_GE(everything->sessions_size(), 4);
  std::vector<std::string> all;
  for (const v1::Session& s : everything->sessions()) all.push_back(s.id());
  EXPECT_TRUE(std::is_sorted(all.begin(), all.end()));

  std::vector<std::string> paged;
  std::string token;
  do {
    absl::StatusOr<v1::ListSessionsResponse> page = client_->ListSessionsPage(2, token);
    ASSERT_TRUE(page.ok()) << page.status();
    EXPECT_LE(page->sessions_size(), 2);
    for (const v1::Session& s : page->sessions()) paged.push_back(s.id());
    token = page->next_page_token();
  } while (!token.empty() && paged.size() <= all.size());
  EXPECT_EQ(paged, all);
  absl::StatusOr<std::vector<v1::Session>> followed = client_->ListSessions(1);
  ASSERT_TRUE(followed.ok()) << followed.status();
  EXPECT_EQ(followed->size(), all.size());
}

}  // namespace
}  // namespace opportune::testing
