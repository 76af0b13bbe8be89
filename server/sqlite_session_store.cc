// The default store: one SQLite file in WAL mode with synchronous=NORMAL, which makes
// every committed write survive the process being killed (kill -9); an operating
// system crash may lose the last transactions. One connection, serialized by a mutex:
// the writes are small, and SQLite serializes writers anyway. The connection holds the
// file's lock for its lifetime (locking_mode=EXCLUSIVE): a second server on the same
// file is refused at start-up instead of interleaving writes, and a commit costs no
// lock system calls (half of a small update's cost on a virtual machine).
//
// The file is the store only while it is the file opened: deleted or replaced under a
// running server, writes would go to an unlinked inode and vanish at the next start.
// Every write (and Check, which health asks) compares the path's device and inode
// with those opened, and refuses with UNAVAILABLE once they differ.
#include <sqlite3.h>
#include <sys/stat.h>

#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "server/session_store.h"
#include "server/store_errors.h"

namespace opportune::server {
namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS blobs (
  sha256 TEXT PRIMARY KEY,
  data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS sessions (
  id TEXT PRIMARY KEY,
  tenant TEXT NOT NULL,
  created_unix_ms INTEGER NOT NULL,
  request BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS robots (
  session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  robot_id TEXT NOT NULL,
  incarnation INTEGER NOT NULL DEFAULT 0,
  seq INTEGER NOT NULL,
  mode INTEGER NOT NULL,
  model_state INTEGER NOT NULL,
  automaton_state INTEGER NOT NULL,
  rule INTEGER NOT NULL,
  aim INTEGER NOT NULL,
  improved INTEGER NOT NULL,
  last_response BLOB NOT NULL,
  PRIMARY KEY (session_id, robot_id)
);
)sql";

// A prepared statement borrowed from the store's cache (preparing costs more than a
// small write), reset and unbound on destruction so the next user finds it clean.
class Statement {
 public:
  Statement(sqlite3* db, sqlite3_stmt* stmt, int status)
      : db_(db), stmt_(stmt), status_(status) {}
  ~Statement() {
    if (stmt_ != nullptr) {
      sqlite3_reset(stmt_);
      sqlite3_clear_bindings(stmt_);
    }
  }
  Statement(const Statement&) = delete;
  Statement(Statement&& other) noexcept
      : db_(other.db_),
        stmt_(std::exchange(other.stmt_, nullptr)),
        status_(other.status_) {}
  Statement& operator=(const Statement&) = delete;

  void Bind(int i, absl::string_view text) {
    sqlite3_bind_text(stmt_, i, text.data(), static_cast<int>(text.size()),
                      SQLITE_TRANSIENT);
  }
  void BindBlob(int i, absl::string_view bytes) {
    sqlite3_bind_blob64(stmt_, i, bytes.data(), bytes.size(), SQLITE_TRANSIENT);
  }
  void Bind(int i, int64_t value) { sqlite3_bind_int64(stmt_, i, value); }
  // SQLITE_ROW, SQLITE_DONE or an error code.
  int Step() { return status_ == SQLITE_OK ? sqlite3_step(stmt_) : status_; }
  int64_t Int(int i) { return sqlite3_column_int64(stmt_, i); }
  std::string Bytes(int i) {
    const void* data = sqlite3_column_blob(stmt_, i);
    const int n = sqlite3_column_bytes(stmt_, i);
    return data == nullptr ? std::string()
                           : std::string(static_cast<const char*>(data), size_t(n));
  }
  absl::Status Error(absl::string_view what) const {
    return StoreError(SqliteFault(status_ != SQLITE_OK ? status_ : sqlite3_errcode(db_),
                                  sqlite3_system_errno(db_)),
                      "sqlite", what, sqlite3_errmsg(db_));
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_;
  int status_;
};

class SqliteSessionStore : public SessionStore {
 public:
  SqliteSessionStore(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  ~SqliteSessionStore() override {
    for (auto& [sql, stmt] : statements_) sqlite3_finalize(stmt);
    sqlite3_close(db_);
  }

  absl::Status Init() {
    for (const char* sql :
         {"PRAGMA busy_timeout=200;", "PRAGMA locking_mode=EXCLUSIVE;",
          "PRAGMA journal_mode=WAL;", "PRAGMA synchronous=NORMAL;",
          "PRAGMA foreign_keys=ON;", kSchema, "BEGIN IMMEDIATE; COMMIT;"}) {
      char* message = nullptr;
      const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &message);
      if (rc == SQLITE_BUSY) {
        sqlite3_free(message);
        return absl::FailedPreconditionError(
            "the session store is in use by another process (one server per file)");
      }
      if (rc != SQLITE_OK) {
        absl::Status s = StoreError(SqliteFault(rc), "sqlite", "opening",
                                    message != nullptr ? message : sqlite3_errstr(rc));
        sqlite3_free(message);
        return s;
      }
    }
    if (absl::Status s = AddIncarnations(); !s.ok()) return s;
    struct stat opened;
    if (stat(path_.c_str(), &opened) != 0) {
      return StoreError(StoreFault::kUnavailable, "sqlite", "opening",
                        absl::StrCat("cannot stat `", path_, "`"));
    }
    device_ = opened.st_dev;
    inode_ = opened.st_ino;
    return absl::OkStatus();
  }

  absl::Status Check() override {
    absl::MutexLock lock(&mu_);
    return CheckFile();
  }

  absl::Status PutBlob(absl::string_view sha256, absl::string_view data) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    Statement st = Prepare("INSERT OR IGNORE INTO blobs (sha256, data) VALUES (?, ?)");
    st.Bind(1, sha256);
    st.BindBlob(2, data);
    return st.Step() == SQLITE_DONE ? absl::OkStatus() : st.Error("storing a blob");
  }
  absl::StatusOr<bool> HasBlob(absl::string_view sha256) override {
    absl::MutexLock lock(&mu_);
    Statement st = Prepare("SELECT 1 FROM blobs WHERE sha256 = ?");
    st.Bind(1, sha256);
    const int rc = st.Step();
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) return st.Error("looking up a blob");
    return rc == SQLITE_ROW;
  }
  absl::StatusOr<std::string> GetBlob(absl::string_view sha256) override {
    absl::MutexLock lock(&mu_);
    Statement st = Prepare("SELECT data FROM blobs WHERE sha256 = ?");
    st.Bind(1, sha256);
    const int rc = st.Step();
    if (rc == SQLITE_DONE)
      return absl::NotFoundError(absl::StrCat("no blob with sha256 ", sha256));
    if (rc != SQLITE_ROW) return st.Error("reading a blob");
    return st.Bytes(0);
  }
  absl::StatusOr<uint64_t> CountBlobs() override {
    absl::MutexLock lock(&mu_);
    Statement st = Prepare("SELECT COUNT(*) FROM blobs");
    if (st.Step() != SQLITE_ROW) return st.Error("counting blobs");
    return static_cast<uint64_t>(st.Int(0));
  }

  absl::Status PutSession(const StoredSession& s) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    Statement st = Prepare(
        "INSERT OR REPLACE INTO sessions (id, tenant, created_unix_ms, request) "
        "VALUES (?, ?, ?, ?)");
    st.Bind(1, s.id);
    st.Bind(2, s.tenant);
    st.Bind(3, s.created_unix_ms);
    st.BindBlob(4, s.request);
    return st.Step() == SQLITE_DONE ? absl::OkStatus() : st.Error("storing a session");
  }
  absl::Status DeleteSession(absl::string_view id) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    Statement st = Prepare("DELETE FROM sessions WHERE id = ?");  // robots cascade
    st.Bind(1, id);
    return st.Step() == SQLITE_DONE ? absl::OkStatus() : st.Error("deleting a session");
  }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override {
    absl::MutexLock lock(&mu_);
    Statement st =
        Prepare("SELECT id, tenant, created_unix_ms, request FROM sessions ORDER BY id");
    std::vector<StoredSession> out;
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) {
      out.push_back({st.Bytes(0), st.Bytes(1), st.Int(2), st.Bytes(3)});
    }
    if (rc != SQLITE_DONE) return st.Error("loading sessions");
    return out;
  }

  absl::Status CreateRobot(const StoredRobot& r) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    Statement st = Prepare(
        "INSERT INTO robots (session_id, robot_id, seq, mode, model_state, "
        "automaton_state, rule, aim, improved, last_response, incarnation) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
    BindRobot(st, r);
    const int rc = st.Step();
    if (rc == SQLITE_CONSTRAINT &&
        sqlite3_extended_errcode(db_) == SQLITE_CONSTRAINT_FOREIGNKEY) {
      return absl::NotFoundError(absl::StrCat("session ", r.session_id, " is gone"));
    }
    if (rc == SQLITE_CONSTRAINT) {
      absl::StatusOr<StoredRobot> there = LoadRobotLocked(r.session_id, r.robot_id);
      if (there.ok() && there->incarnation == r.incarnation) return absl::OkStatus();
      return absl::AlreadyExistsError(absl::StrCat("robot ", r.robot_id, " exists"));
    }
    return rc == SQLITE_DONE ? absl::OkStatus() : st.Error("storing a robot");
  }
  absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) override {
    if (writes.empty()) return absl::OkStatus();
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    if (absl::Status s = Exec("BEGIN IMMEDIATE"); !s.ok()) return s;
    for (const RobotWrite& w : writes) {
      if (absl::Status s = UpdateRobotLocked(w.robot, w.expected_seq); !s.ok()) {
        Exec("ROLLBACK").IgnoreError();  // none of them is stored
        return s;
      }
    }
    absl::Status s = Exec("COMMIT");
    if (!s.ok()) Exec("ROLLBACK").IgnoreError();
    return s;
  }

  absl::Status UpdateRobot(const StoredRobot& r, uint64_t expected_seq) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    return UpdateRobotLocked(r, expected_seq);
  }
  absl::Status UpdateRobotLocked(const StoredRobot& r, uint64_t expected_seq)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    Statement st = Prepare(
        "UPDATE robots SET seq = ?3, mode = ?4, model_state = ?5, "
        "automaton_state = ?6, rule = ?7, aim = ?8, improved = ?9, "
        "last_response = ?10 WHERE session_id = ?1 AND robot_id = ?2 AND seq = ?12 "
        "AND incarnation = ?11");
    BindRobot(st, r);
    st.Bind(12, static_cast<int64_t>(expected_seq));
    if (st.Step() != SQLITE_DONE) return st.Error("updating a robot");
    if (sqlite3_changes(db_) == 1) return absl::OkStatus();
    Statement check = Prepare(
        "SELECT seq, incarnation FROM robots WHERE session_id = ? AND robot_id = ?");
    check.Bind(1, r.session_id);
    check.Bind(2, r.robot_id);
    const int rc = check.Step();
    if (rc == SQLITE_DONE) {
      return absl::NotFoundError(absl::StrCat("robot ", r.robot_id, " is gone"));
    }
    if (rc != SQLITE_ROW) return check.Error("updating a robot");
    if (static_cast<uint64_t>(check.Int(1)) != r.incarnation) {
      return absl::AbortedError(
          absl::StrCat("robot ", r.robot_id, " was deleted and created again"));
    }
    return absl::AbortedError(absl::StrCat("robot ", r.robot_id, " is at seq ",
                                           check.Int(0), ", not ", expected_seq));
  }
  absl::Status DeleteRobot(absl::string_view session_id,
                           absl::string_view robot_id) override {
    absl::MutexLock lock(&mu_);
    if (absl::Status s = CheckFile(); !s.ok()) return s;
    Statement st = Prepare("DELETE FROM robots WHERE session_id = ? AND robot_id = ?");
    st.Bind(1, session_id);
    st.Bind(2, robot_id);
    return st.Step() == SQLITE_DONE ? absl::OkStatus() : st.Error("deleting a robot");
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobots() override {
    absl::MutexLock lock(&mu_);
    return Robots(
        Prepare("SELECT session_id, robot_id, seq, mode, model_state, automaton_state, "
                "rule, aim, "
                "improved, last_response, incarnation FROM robots ORDER BY session_id, "
                "robot_id"),
        "loading robots");
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) override {
    absl::MutexLock lock(&mu_);
    Statement st = Prepare(
        "SELECT session_id, robot_id, seq, mode, model_state, automaton_state, rule, "
        "aim, "
        "improved, last_response, incarnation FROM robots WHERE session_id = ? ORDER BY "
        "robot_id");
    st.Bind(1, session_id);
    return Robots(std::move(st), "loading a session's robots");
  }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                        absl::string_view robot_id) override {
    absl::MutexLock lock(&mu_);
    return LoadRobotLocked(session_id, robot_id);
  }
  absl::StatusOr<StoredRobot> LoadRobotLocked(absl::string_view session_id,
                                              absl::string_view robot_id)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    Statement st = Prepare(
        "SELECT session_id, robot_id, seq, mode, model_state, automaton_state, rule, "
        "aim, improved, last_response, incarnation FROM robots "
        "WHERE session_id = ? AND robot_id = ?");
    st.Bind(1, session_id);
    st.Bind(2, robot_id);
    absl::StatusOr<std::vector<StoredRobot>> r = Robots(std::move(st), "loading a robot");
    if (!r.ok()) return r.status();
    if (r->empty()) return absl::NotFoundError(absl::StrCat("no robot ", robot_id));
    return r->front();
  }
  absl::StatusOr<StoredSession> LoadSession(absl::string_view id) override {
    absl::MutexLock lock(&mu_);
    Statement st =
        Prepare("SELECT id, tenant, created_unix_ms, request FROM sessions WHERE id = ?");
    st.Bind(1, id);
    const int rc = st.Step();
    if (rc == SQLITE_DONE) return absl::NotFoundError(absl::StrCat("no session ", id));
    if (rc != SQLITE_ROW) return st.Error("loading a session");
    return StoredSession{st.Bytes(0), st.Bytes(1), st.Int(2), st.Bytes(3)};
  }

 private:
  static absl::StatusOr<std::vector<StoredRobot>> Robots(Statement st,
                                                         absl::string_view what) {
    std::vector<StoredRobot> out;
    int rc;
    while ((rc = st.Step()) == SQLITE_ROW) {
      StoredRobot r;
      r.session_id = st.Bytes(0);
      r.robot_id = st.Bytes(1);
      r.seq = static_cast<uint64_t>(st.Int(2));
      r.mode = static_cast<int>(st.Int(3));
      r.model_state = static_cast<uint32_t>(st.Int(4));
      r.automaton_state = static_cast<uint32_t>(st.Int(5));
      r.rule = static_cast<int>(st.Int(6));
      r.aim = static_cast<int>(st.Int(7));
      r.improved = st.Int(8) != 0;
      r.last_response = st.Bytes(9);
      r.incarnation = static_cast<uint64_t>(st.Int(10));
      out.push_back(std::move(r));
    }
    if (rc != SQLITE_DONE) return st.Error(what);
    return out;
  }

  // The cached statement for `sql` (a literal: its address is the key).
  Statement Prepare(const char* sql) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    sqlite3_stmt*& stmt = statements_[sql];
    int status = SQLITE_OK;
    if (stmt == nullptr) status = sqlite3_prepare_v2(db_, sql, -1, &stmt, nullptr);
    return {db_, stmt, status};
  }

  static void BindRobot(Statement& st, const StoredRobot& r) {
    st.Bind(1, r.session_id);
    st.Bind(2, r.robot_id);
    st.Bind(3, static_cast<int64_t>(r.seq));
    st.Bind(4, int64_t{r.mode});
    st.Bind(5, int64_t{r.model_state});
    st.Bind(6, int64_t{r.automaton_state});
    st.Bind(7, int64_t{r.rule});
    st.Bind(8, int64_t{r.aim});
    st.Bind(9, int64_t{r.improved ? 1 : 0});
    st.BindBlob(10, r.last_response);
    st.Bind(11, static_cast<int64_t>(r.incarnation));  // the bits, read back as such
  }

  // Files made before robots had incarnations get the column (their robots are
  // incarnation 0).
  absl::Status AddIncarnations() {
    absl::MutexLock lock(&mu_);
    Statement st = Prepare(
        "SELECT 1 FROM pragma_table_info('robots') "
        "WHERE name = 'incarnation'");
    const int rc = st.Step();
    if (rc == SQLITE_ROW) return absl::OkStatus();
    if (rc != SQLITE_DONE) return st.Error("reading the schema");
    return Exec("ALTER TABLE robots ADD COLUMN incarnation INTEGER NOT NULL DEFAULT 0");
  }

  absl::Status CheckFile() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    struct stat now;
    if (stat(path_.c_str(), &now) != 0) {
      return StoreError(StoreFault::kUnavailable, "sqlite", "writing",
                        absl::StrCat("`", path_,
                                     "` was deleted under the server; its writes "
                                     "would be lost: restore the file and restart"));
    }
    if (now.st_dev != device_ || now.st_ino != inode_) {
      return StoreError(StoreFault::kUnavailable, "sqlite", "writing",
                        absl::StrCat("`", path_,
                                     "` was replaced under the server (not the file "
                                     "opened); restart the server to open it"));
    }
    return absl::OkStatus();
  }

  absl::Status Exec(const char* sql) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) == SQLITE_OK) {
      return absl::OkStatus();
    }
    absl::Status s =
        StoreError(SqliteFault(sqlite3_errcode(db_), sqlite3_system_errno(db_)), "sqlite",
                   sql, message != nullptr ? message : "unknown error");
    sqlite3_free(message);
    return s;
  }

  absl::Mutex mu_;
  sqlite3* db_ ABSL_PT_GUARDED_BY(mu_);
  absl::flat_hash_map<const char*, sqlite3_stmt*> statements_ ABSL_GUARDED_BY(mu_);
  const std::string path_;
  dev_t device_ = 0;  // of the file opened
  ino_t inode_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<SessionStore>> OpenSqliteSessionStore(
    const std::string& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                      nullptr) != SQLITE_OK) {
    absl::Status s = absl::FailedPreconditionError(
        absl::StrCat("cannot open the session store `", path,
                     "`: ", db != nullptr ? sqlite3_errmsg(db) : "out of memory"));
    sqlite3_close(db);
    return s;
  }
  auto store = std::make_unique<SqliteSessionStore>(db, path);
  if (absl::Status s = store->Init(); !s.ok()) return s;
  return store;
}

}  // namespace opportune::server
