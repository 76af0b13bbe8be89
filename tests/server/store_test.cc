// The session stores (SQLite and memory) against one contract, the caches, the token
// file and the error-detail mapping: in-process unit tests of the server's parts.
#include <sched.h>
#include <sqlite3.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "server/lru_cache.h"
#include "server/metrics.h"
#include "server/session_store.h"
#include "server/store_errors.h"
#include "server/tenants.h"
#include "tests/server/server_process.h"
#include "tests/server/store_contract.h"

namespace opportune::server {
namespace {

using ::testing::HasSubstr;

StoredRobot Robot(const std::string& session, const std::string& id, uint64_t seq) {
  StoredRobot r;
  r.session_id = session;
  r.robot_id = id;
  r.seq = seq;
  r.model_state = 7;
  r.automaton_state = 3;
  r.rule = 2;
  r.aim = 1;
  r.improved = true;
  r.last_response = absl::StrCat("response-", seq, std::string("\0binary", 7));
  return r;
}

class StoreTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("store");
    store_ = Open();
  }
  std::unique_ptr<SessionStore> Open() {
    const std::string url =
        GetParam() == "sqlite" ? "sqlite:" + dir_ + "/s.db" : "memory";
    absl::StatusOr<std::unique_ptr<SessionStore>> s = OpenSessionStore(url);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *std::move(s) : nullptr;
  }
  std::string dir_;
  std::unique_ptr<SessionStore> store_;
};

TEST_P(StoreTest, BlobsAreContentAddressedAndIdempotent) {
  const std::string data("model\0bytes", 11);
  const std::string sha = Sha256Hex(data);
  EXPECT_FALSE(store_->HasBlob(sha).value());
  ASSERT_TRUE(store_->PutBlob(sha, data).ok());
  ASSERT_TRUE(store_->PutBlob(sha, data).ok());
  EXPECT_TRUE(store_->HasBlob(sha).value());
  EXPECT_EQ(store_->GetBlob(sha).value(), data);
  EXPECT_EQ(store_->CountBlobs().value(), 1u);
  EXPECT_EQ(store_->GetBlob(std::string(64, '0')).status().code(),
            absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, RobotUpdatesAreCompareAndSet) {
  ASSERT_TRUE(store_->PutSession({"s1", "alpha", 123, "request"}).ok());
  ASSERT_TRUE(store_->CreateRobot(Robot("s1", "r", 0)).ok());
  StoredRobot other = Robot("s1", "r", 0);
  other.incarnation = 99;  // another creation of the same id
  EXPECT_EQ(store_->CreateRobot(other).code(), absl::StatusCode::kAlreadyExists);
  ASSERT_TRUE(store_->UpdateRobot(Robot("s1", "r", 1), 0).ok());
  // A second writer that also read seq 0 loses.
  EXPECT_EQ(store_->UpdateRobot(Robot("s1", "r", 1), 0).code(),
            absl::StatusCode::kAborted);
  ASSERT_TRUE(store_->UpdateRobot(Robot("s1", "r", 2), 1).ok());
  std::vector<StoredRobot> robots = store_->LoadRobots().value();
  ASSERT_EQ(robots.size(), 1u);
  EXPECT_EQ(robots[0].seq, 2u);
  EXPECT_EQ(robots[0].last_response, Robot("s1", "r", 2).last_response);
  EXPECT_EQ(robots[0].aim, 1);
  EXPECT_TRUE(robots[0].improved);
  ASSERT_TRUE(store_->DeleteRobot("s1", "r").ok());
  EXPECT_EQ(store_->UpdateRobot(Robot("s1", "r", 3), 2).code(),
            absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, DeletingASessionDeletesItsRobots) {
  ASSERT_TRUE(store_->PutSession({"s1", "alpha", 1, "a"}).ok());
  ASSERT_TRUE(store_->PutSession({"s2", "beta", 2, "b"}).ok());
  ASSERT_TRUE(store_->CreateRobot(Robot("s1", "r1", 0)).ok());
  ASSERT_TRUE(store_->CreateRobot(Robot("s2", "r2", 0)).ok());
  ASSERT_TRUE(store_->DeleteSession("s1").ok());
  std::vector<StoredSession> sessions = store_->LoadSessions().value();
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0].id, "s2");
  EXPECT_EQ(sessions[0].tenant, "beta");
  std::vector<StoredRobot> robots = store_->LoadRobots().value();
  ASSERT_EQ(robots.size(), 1u);
  EXPECT_EQ(robots[0].robot_id, "r2");
}

TEST_P(StoreTest, SqliteKeepsEverythingAcrossReopening) {
  if (GetParam() != "sqlite") GTEST_SKIP() << "the memory store keeps nothing by design";
  ASSERT_TRUE(store_->PutSession({"s1", "alpha", 42, std::string("req\0x", 5)}).ok());
  ASSERT_TRUE(store_->CreateRobot(Robot("s1", "r", 0)).ok());
  ASSERT_TRUE(store_->UpdateRobot(Robot("s1", "r", 1), 0).ok());
  store_.reset();
  store_ = Open();
  std::vector<StoredSession> sessions = store_->LoadSessions().value();
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0].request, std::string("req\0x", 5));
  EXPECT_EQ(sessions[0].created_unix_ms, 42);
  EXPECT_EQ(store_->LoadRobots().value().at(0).seq, 1u);
}

TEST_P(StoreTest, KeepsTheRobotWriteContract) {
  testing::CheckRobotWriteContract(*store_);
}

TEST_P(StoreTest, SqliteRefusesASecondOpenerOfTheSameFile) {
  if (GetParam() != "sqlite") GTEST_SKIP() << "the memory store has no file";
  ASSERT_TRUE(store_->PutSession({"s1", "alpha", 1, "a"}).ok());
  absl::StatusOr<std::unique_ptr<SessionStore>> second =
      OpenSessionStore("sqlite:" + dir_ + "/s.db");
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(second.status().message()),
              ::testing::HasSubstr("in use by another process"));
  // The first keeps working, and once it is closed the file opens again.
  ASSERT_TRUE(store_->PutSession({"s2", "alpha", 2, "b"}).ok());
  store_.reset();
  store_ = Open();
  ASSERT_NE(store_, nullptr);
  EXPECT_EQ(store_->LoadSessions().value().size(), 2u);
}

TEST_P(StoreTest, SqliteRefusesWritesOnceItsFileIsDeletedOrReplaced) {
  if (GetParam() != "sqlite") GTEST_SKIP() << "the memory store has no file";
  ASSERT_TRUE(store_->PutSession({"s1", "alpha", 1, "a"}).ok());
  ASSERT_TRUE(store_->CreateRobot(Robot("s1", "r", 0)).ok());
  EXPECT_TRUE(store_->Check().ok());
  // Deleted: its writes would go to an unlinked file and vanish at the next start.
  ASSERT_EQ(unlink((dir_ + "/s.db").c_str()), 0);
  for (const absl::Status& s :
       {store_->Check(), store_->PutSession({"s2", "alpha", 2, "b"}),
        store_->UpdateRobot(Robot("s1", "r", 1), 0),
        store_->UpdateRobots({RobotWrite{Robot("s1", "r", 1), 0}}),
        store_->CreateRobot(Robot("s1", "q", 0)), store_->PutBlob("ab", "x"),
        store_->DeleteRobot("s1", "r"), store_->DeleteSession("s1")}) {
    EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
    EXPECT_EQ(rpc::ReasonOf(s), "STORE_UNAVAILABLE") << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr("was deleted under the server"));
  }
  // Replaced by another file under the same name: not the file opened either.
  store_.reset();
  store_ = Open();
  ASSERT_TRUE(store_->PutSession({"s3", "alpha", 3, "c"}).ok());
  const std::string other = dir_ + "/other.db";
  ASSERT_TRUE(OpenSessionStore("sqlite:" + other).ok());
  ASSERT_EQ(rename(other.c_str(), (dir_ + "/s.db").c_str()), 0);
  const absl::Status replaced = store_->PutSession({"s4", "alpha", 4, "d"});
  EXPECT_EQ(replaced.code(), absl::StatusCode::kUnavailable) << replaced;
  EXPECT_THAT(std::string(replaced.message()), HasSubstr("was replaced"));
}

TEST_P(StoreTest, SqliteOnAFullDiskIsResourceExhausted) {
  if (GetParam() != "sqlite") GTEST_SKIP() << "the memory store has no file";
  store_.reset();
  // A child with a disk of its own, full at 1 MiB: a tmpfs mounted in a private mount
  // namespace (needs CAP_SYS_ADMIN, as root has). It writes blobs until the store
  // refuses and exits with what the refusal said.
  const std::string disk = dir_ + "/disk";
  ASSERT_EQ(mkdir(disk.c_str(), 0700), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    if (unshare(CLONE_NEWNS) != 0 ||
        mount("none", "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
        mount("none", disk.c_str(), "tmpfs", 0, "size=1m") != 0) {
      _exit(20);
    }
    absl::StatusOr<std::unique_ptr<SessionStore>> store =
        OpenSessionStore("sqlite:" + disk + "/full.db");
    if (!store.ok()) _exit(10);
    const std::string blob(64 << 10, 'b');
    for (int i = 0; i < 64; ++i) {
      const absl::Status s = (*store)->PutBlob(absl::StrCat(i), blob);
      if (s.ok()) continue;
      const bool full = s.code() == absl::StatusCode::kResourceExhausted &&
                        rpc::ReasonOf(s) == "STORE_FULL";
      std::fprintf(stderr, "refused: %s\n", s.ToString().c_str());
      _exit(full ? 0 : 11);
    }
    _exit(12);  // never refused
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 20) GTEST_SKIP() << "no private tmpfs here (not root?)";
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: not opened, 11: another error, 12: no error";
}

INSTANTIATE_TEST_SUITE_P(Stores, StoreTest, ::testing::Values("sqlite", "memory"));

TEST(StoreUrlTest, UnknownStoresAndUnopenableFilesAreErrors) {
  EXPECT_EQ(OpenSessionStore("postgres://x").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenSessionStore("sqlite:").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(OpenSessionStore("sqlite:/nonexistent-dir/x/y.db").ok());
}

TEST(LruCacheTest, EvictsLeastRecentlyUsedBeyondCapacityAndCounts) {
  LruCache<int> cache(100);
  cache.Insert("a", std::make_shared<const int>(1), 40);
  cache.Insert("b", std::make_shared<const int>(2), 40);
  ASSERT_NE(cache.Find("a"), nullptr);                    // a is now the most recent
  cache.Insert("c", std::make_shared<const int>(3), 40);  // evicts b
  EXPECT_EQ(cache.Find("b"), nullptr);
  EXPECT_EQ(*cache.Find("a"), 1);
  EXPECT_EQ(*cache.Find("c"), 3);
  std::shared_ptr<const int> kept = cache.Find("a");
  cache.Insert("huge", std::make_shared<const int>(4), 1000);  // larger than the cache
  EXPECT_EQ(cache.Find("huge"), nullptr);
  const CacheCounts counts = cache.Counts();
  EXPECT_EQ(counts.entries, 2u);
  EXPECT_EQ(counts.bytes, 80u);
  EXPECT_EQ(counts.evictions, 1u);
  EXPECT_EQ(counts.hits, 4u);
  EXPECT_EQ(counts.misses, 2u);
  cache.Insert("a", std::make_shared<const int>(5), 10);  // replace
  EXPECT_EQ(cache.Counts().bytes, 50u);
  EXPECT_EQ(*kept, 1);  // an evicted or replaced value lives on with its users
}

TEST(TenantsTest, TokensMapToTenants) {
  absl::StatusOr<Tenants> t = Tenants::Parse(
      "# comment\n\nalpha-token alpha\n  beta-token\tbeta  # trailing\n", "t");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_TRUE(t->enabled());
  EXPECT_EQ(t->Authenticate("Bearer alpha-token").value(), "alpha");
  EXPECT_EQ(t->Authenticate("bearer beta-token").value(), "beta");
  EXPECT_EQ(t->Authenticate("Bearer gamma").status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(t->Authenticate("").status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(t->Authenticate("alpha-token").status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_THAT(std::string(Tenants::Parse("a b c\n", "tokens").status().message()),
              HasSubstr("tokens:1:"));
  EXPECT_THAT(std::string(Tenants::Parse("x a\ny b\nx c\n", "tokens").status().message()),
              HasSubstr("tokens:3: this token is listed twice"));
  EXPECT_EQ(Tenants().Authenticate("").value(), "default");
}

TEST(StatusDetailsTest, FieldReasonAndMetadataSurviveTheWire) {
  absl::Status s =
      rpc::WithReason(rpc::WithField(absl::FailedPreconditionError("stale"), "seq"),
                      "STALE_SEQUENCE", {{"expected_seq", "5"}});
  const grpc::Status wire = rpc::ToGrpcStatus(s);
  EXPECT_EQ(wire.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  google::rpc::Status decoded;
  ASSERT_TRUE(decoded.ParseFromString(wire.error_details()));
  ASSERT_EQ(decoded.details_size(), 2);
  google::rpc::BadRequest bad;
  ASSERT_TRUE(decoded.details(0).UnpackTo(&bad));
  EXPECT_EQ(bad.field_violations(0).field(), "seq");
  google::rpc::ErrorInfo info;
  ASSERT_TRUE(decoded.details(1).UnpackTo(&info));
  EXPECT_EQ(info.domain(), "opportune.v1");
  EXPECT_EQ(info.reason(), "STALE_SEQUENCE");
  const absl::Status back = rpc::FromGrpcStatus(wire);
  EXPECT_EQ(back.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(back.message(), "stale");
  EXPECT_EQ(rpc::FieldOf(back), "seq");
  EXPECT_EQ(rpc::ReasonOf(back), "STALE_SEQUENCE");
  EXPECT_EQ(rpc::MetadataOf(back, "expected_seq"), "5");
  // A status without details (e.g. from gRPC itself) decodes to its code and message.
  const absl::Status plain = rpc::FromGrpcStatus(
      grpc::Status(grpc::StatusCode::UNAVAILABLE, "connection refused"));
  EXPECT_EQ(plain.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(rpc::ReasonOf(plain), "");
}

TEST(ContentHashTest, KnownDigestsAndIncrementalUpdates) {
  EXPECT_EQ(Sha256Hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  Sha256 h;
  h.Update("a");
  h.Update("bc");
  EXPECT_EQ(h.HexDigest(), Sha256Hex("abc"));
  EXPECT_TRUE(IsSha256Hex(Sha256Hex("x")));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'G')));
  EXPECT_FALSE(IsSha256Hex(std::string(63, 'a')));
}

TEST(MetricsTest, RendersPrometheusTextWithCumulativeBuckets) {
  Metrics m;
  m.CountRequest("GetAction", "OK", 0.0002);
  m.CountRequest("GetAction", "OK", 0.003);
  m.CountRequest("GetAction", "NOT_FOUND", 0.0001);
  m.ObserveSolve(0.5, false);
  m.ObserveSolve(0, true);
  const std::string text = m.Render({{"opportune_sessions", 3}});
  EXPECT_THAT(
      text, HasSubstr("opportune_requests_total{method=\"GetAction\",code=\"OK\"} 2\n"));
  EXPECT_THAT(
      text,
      HasSubstr("opportune_requests_total{method=\"GetAction\",code=\"NOT_FOUND\"} 1\n"));
  EXPECT_THAT(
      text,
      HasSubstr(
          "opportune_request_seconds_bucket{method=\"GetAction\",le=\"0.0001\"} 1\n"));
  EXPECT_THAT(
      text,
      HasSubstr(
          "opportune_request_seconds_bucket{method=\"GetAction\",le=\"0.00025\"} 2\n"));
  EXPECT_THAT(
      text,
      HasSubstr(
          "opportune_request_seconds_bucket{method=\"GetAction\",le=\"+Inf\"} 3\n"));
  EXPECT_THAT(text,
              HasSubstr("opportune_request_seconds_count{method=\"GetAction\"} 3\n"));
  EXPECT_THAT(text, HasSubstr("opportune_solve_seconds_count 1\n"));
  EXPECT_THAT(text, HasSubstr("opportune_solves_from_cache_total 1\n"));
  EXPECT_THAT(text, HasSubstr("# TYPE opportune_sessions gauge\nopportune_sessions 3\n"));
}

TEST(StoreErrorsTest, FaultsMapToCodesAClientCanActOn) {
  EXPECT_EQ(RedisFault("LOADING Redis is loading the dataset in memory"),
            StoreFault::kUnavailable);
  EXPECT_EQ(RedisFault("BUSY Redis is busy running a script"), StoreFault::kUnavailable);
  EXPECT_EQ(RedisFault("READONLY You can't write against a read only replica."),
            StoreFault::kUnavailable);
  EXPECT_EQ(RedisFault("OOM command not allowed when used memory > 'maxmemory'."),
            StoreFault::kFull);
  EXPECT_EQ(RedisFault("ERR unknown command"), StoreFault::kOther);
  EXPECT_EQ(RedisFault(""), StoreFault::kOther);
  EXPECT_EQ(SqliteFault(SQLITE_FULL), StoreFault::kFull);
  EXPECT_EQ(SqliteFault(SQLITE_IOERR_WRITE), StoreFault::kUnavailable);
  EXPECT_EQ(SqliteFault(SQLITE_IOERR_WRITE, ENOSPC), StoreFault::kFull);
  EXPECT_EQ(SqliteFault(SQLITE_IOERR_WRITE, EDQUOT), StoreFault::kFull);
  EXPECT_EQ(SqliteFault(SQLITE_BUSY), StoreFault::kUnavailable);
  EXPECT_EQ(SqliteFault(SQLITE_CORRUPT), StoreFault::kCorrupt);
  EXPECT_EQ(SqliteFault(SQLITE_CONSTRAINT), StoreFault::kOther);
  const absl::Status full = StoreError(StoreFault::kFull, "sqlite", "storing", "disk");
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(rpc::ReasonOf(full), "STORE_FULL");
  EXPECT_EQ(rpc::ReasonOf(StoreError(StoreFault::kCorrupt, "s", "w", "x")),
            "STORE_CORRUPT");
  EXPECT_EQ(StoreError(StoreFault::kOther, "s", "w", "x").code(),
            absl::StatusCode::kInternal);
  // The store's words are quoted bounded and as valid UTF-8, whatever they hold.
  const absl::Status hostile =
      StoreError(StoreFault::kUnavailable, "redis", "EVAL", std::string(100000, '\xff'));
  EXPECT_LT(hostile.message().size(), 600u);
  EXPECT_EQ(opportune::EscapeToUtf8(hostile.message()), hostile.message());
}

}  // namespace
}  // namespace opportune::server
