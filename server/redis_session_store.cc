// The shared store of a multi-replica deployment: every replica reads and writes the
// same Redis, so any replica can adopt any session. Keys (prefix "opportune:"):
//   blob:<sha256>             the bytes                 blobs                set of shas
//   session:<id>              hash tenant, created, request
//   sessions                  set of ids
//   robot:<session>:<robot>   hash incarnation, seq, mode, model_state,
//                             automaton_state, rule, aim, improved, last_response
//   robots:<session>          set of robot ids
// Multi-key changes and the compare-and-set on a robot's incarnation and seq run as Lua
// scripts, which Redis executes atomically, so concurrent writers on several replicas
// are safe. A command whose connection broke is sent again once on a new connection,
// so the scripts are idempotent: a creation or update that finds itself already
// stored (the same incarnation; the same seq and answer) succeeds.
// Durability is Redis's (run it with appendonly yes for per-write durability).
#include <hiredis/hiredis.h>

#include <algorithm>
#include <array>
#include <functional>
#include <memory>
#include <random>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "server/session_store.h"
#include "server/store_errors.h"

namespace opportune::server {
namespace {

constexpr absl::string_view kPrefix = "opportune:";

// KEYS[1] robot hash, KEYS[2] the session's robot set, KEYS[3] the session hash;
// ARGV[1] robot id, ARGV[2] its incarnation, then field/value pairs.
constexpr absl::string_view kCreateRobot = R"lua(
if redis.call('EXISTS', KEYS[3]) == 0 then return 'NOSESSION' end
if redis.call('EXISTS', KEYS[1]) == 1 then
  if redis.call('HGET', KEYS[1], 'incarnation') == ARGV[2] then return 'OK' end
  return 'EXISTS'
end
redis.call('HSET', KEYS[1], unpack(ARGV, 3))
redis.call('SADD', KEYS[2], ARGV[1])
return 'OK'
)lua";

// Robot updates, all or nothing. KEYS: the robot hashes (each robot once); ARGV[1] the
// number of field/value pairs per robot; then per robot its incarnation, expected
// seq, the write's token and the pairs (which store the token as field `write`).
// Checks every compare-and-set first, then writes them all; on a failed check writes
// nothing and names the robot. A robot that holds this write's token is this very
// write, stored by an attempt whose reply was lost: it passes (and is written again,
// unchanged). Another writer's identical update has another token and loses.
constexpr absl::string_view kUpdateRobots = R"lua(
local pairs_per = tonumber(ARGV[1])
local stride = 3 + 2 * pairs_per
for i, key in ipairs(KEYS) do
  local at = 2 + (i - 1) * stride
  local now = redis.call('HMGET', key, 'seq', 'incarnation', 'write')
  if not now[1] then return 'GONE ' .. i end
  if (now[2] or '0') ~= ARGV[at] then return 'AGAIN ' .. i end
  if now[1] ~= ARGV[at + 1] and now[3] ~= ARGV[at + 2] then
    return 'SEQ ' .. i .. ' ' .. now[1]
  end
end
for i, key in ipairs(KEYS) do
  local at = 2 + (i - 1) * stride
  redis.call('HSET', key, unpack(ARGV, at + 3, at + 2 + 2 * pairs_per))
end
return 'OK'
)lua";

// KEYS[1] session hash, KEYS[2] the robot set, KEYS[3] the session set;
// ARGV[1] session id, ARGV[2] the robot key prefix.
constexpr absl::string_view kDeleteSession = R"lua(
for _, robot in ipairs(redis.call('SMEMBERS', KEYS[2])) do
  redis.call('DEL', ARGV[2] .. robot)
end
redis.call('DEL', KEYS[1], KEYS[2])
redis.call('SREM', KEYS[3], ARGV[1])
return 'OK'
)lua";

struct ReplyDeleter {
  void operator()(redisReply* r) const { freeReplyObject(r); }
};
using Reply = std::unique_ptr<redisReply, ReplyDeleter>;

std::string Str(const redisReply* r) {
  return r != nullptr && (r->type == REDIS_REPLY_STRING ||
                          r->type == REDIS_REPLY_STATUS || r->type == REDIS_REPLY_ERROR)
             ? std::string(r->str, r->len)
             : std::string();
}

class RedisSessionStore : public SessionStore {
 public:
  RedisSessionStore(std::string host, int port, int db)
      : host_(std::move(host)), port_(port), db_(db) {}
  ~RedisSessionStore() override {
    for (redisContext* c : idle_) redisFree(c);
  }

  bool shared() const override { return true; }

  // The session's id set alone (a page of ListRobots then loads its own robots).
  absl::StatusOr<std::vector<std::string>> LoadRobotIdsOf(
      absl::string_view session_id) override {
    absl::StatusOr<Reply> ids = Command({"SMEMBERS", Key("robots:", session_id)});
    if (!ids.ok()) return ids.status();
    std::vector<std::string> out;
    out.reserve((*ids)->elements);
    for (size_t i = 0; i < (*ids)->elements; ++i) out.push_back(Str((*ids)->element[i]));
    return out;
  }

  // Opens the first connection (and so checks the address).
  absl::Status Connect() {
    absl::StatusOr<redisContext*> c = NewConnection();
    if (!c.ok()) return c.status();
    absl::MutexLock lock(&mu_);
    ++open_;
    idle_.push_back(*c);
    return absl::OkStatus();
  }

  absl::Status PutBlob(absl::string_view sha256, absl::string_view data) override {
    absl::StatusOr<Reply> r = Command({"SET", Key("blob:", sha256), data, "NX"});
    if (!r.ok()) return r.status();
    return Command({"SADD", Key("blobs"), sha256}).status();
  }
  absl::StatusOr<bool> HasBlob(absl::string_view sha256) override {
    absl::StatusOr<Reply> r = Command({"EXISTS", Key("blob:", sha256)});
    if (!r.ok()) return r.status();
    return (*r)->integer == 1;
  }
  absl::StatusOr<std::string> GetBlob(absl::string_view sha256) override {
    absl::StatusOr<Reply> r = Command({"GET", Key("blob:", sha256)});
    if (!r.ok()) return r.status();
    if ((*r)->type == REDIS_REPLY_NIL) {
      return absl::NotFoundError(absl::StrCat("no blob with sha256 ", sha256));
    }
    return Str(r->get());
  }
  absl::StatusOr<uint64_t> CountBlobs() override {
    absl::StatusOr<Reply> r = Command({"SCARD", Key("blobs")});
    if (!r.ok()) return r.status();
    return static_cast<uint64_t>((*r)->integer);
  }

  absl::Status PutSession(const StoredSession& s) override {
    const std::string created = absl::StrCat(s.created_unix_ms);
    absl::StatusOr<Reply> r = Command({"HSET", Key("session:", s.id), "tenant", s.tenant,
                                       "created", created, "request", s.request});
    if (!r.ok()) return r.status();
    return Command({"SADD", Key("sessions"), s.id}).status();
  }
  absl::Status DeleteSession(absl::string_view id) override {
    return Script(kDeleteSession,
                  {Key("session:", id), Key("robots:", id), Key("sessions")},
                  {std::string(id), absl::StrCat(kPrefix, "robot:", id, ":")})
        .status();
  }
  absl::StatusOr<std::vector<StoredSession>> LoadSessions() override {
    absl::StatusOr<Reply> ids = Command({"SMEMBERS", Key("sessions")});
    if (!ids.ok()) return ids.status();
    std::vector<std::string> sorted;
    for (size_t i = 0; i < (*ids)->elements; ++i)
      sorted.push_back(Str((*ids)->element[i]));
    std::sort(sorted.begin(), sorted.end());
    std::vector<StoredSession> out;
    for (const std::string& id : sorted) {
      absl::StatusOr<StoredSession> s = LoadSession(id);
      if (s.ok()) out.push_back(*std::move(s));  // deleted meanwhile: skipped
    }
    return out;
  }
  absl::StatusOr<StoredSession> LoadSession(absl::string_view id) override {
    absl::StatusOr<Reply> r =
        Command({"HMGET", Key("session:", id), "tenant", "created", "request"});
    if (!r.ok()) return r.status();
    if ((*r)->elements != 3 || (*r)->element[0]->type == REDIS_REPLY_NIL) {
      return absl::NotFoundError(absl::StrCat("no session ", id));
    }
    StoredSession s;
    s.id = std::string(id);
    s.tenant = Str((*r)->element[0]);
    if (!absl::SimpleAtoi(Str((*r)->element[1]), &s.created_unix_ms))
      s.created_unix_ms = 0;
    s.request = Str((*r)->element[2]);
    return s;
  }

  absl::Status CreateRobot(const StoredRobot& robot) override {
    std::vector<std::string> argv = {robot.robot_id, absl::StrCat(robot.incarnation)};
    AppendFields(robot, argv);
    absl::StatusOr<Reply> r =
        Script(kCreateRobot,
               {RobotKey(robot.session_id, robot.robot_id),
                Key("robots:", robot.session_id), Key("session:", robot.session_id)},
               argv);
    if (!r.ok()) return r.status();
    const std::string answer = Str(r->get());
    if (answer == "EXISTS") {
      return absl::AlreadyExistsError(absl::StrCat("robot ", robot.robot_id, " exists"));
    }
    if (answer == "NOSESSION") {
      return absl::NotFoundError(absl::StrCat("session ", robot.session_id, " is gone"));
    }
    return absl::OkStatus();
  }
  // One script, one round trip for any number of robots: all or nothing.
  absl::Status UpdateRobots(const std::vector<RobotWrite>& writes) override {
    if (writes.empty()) return absl::OkStatus();
    const std::string token = WriteToken();
    std::vector<std::string> keys;
    std::vector<std::string> argv = {""};
    size_t pairs_per = 0;
    for (const RobotWrite& w : writes) {
      keys.push_back(RobotKey(w.robot.session_id, w.robot.robot_id));
      argv.push_back(absl::StrCat(w.robot.incarnation));
      argv.push_back(absl::StrCat(w.expected_seq));
      argv.push_back(token);
      const size_t before = argv.size();
      AppendFields(w.robot, argv);
      argv.emplace_back("write");
      argv.push_back(token);
      pairs_per = (argv.size() - before) / 2;
    }
    argv[0] = absl::StrCat(pairs_per);
    absl::StatusOr<Reply> r = Script(kUpdateRobots, keys, argv);
    if (!r.ok()) return r.status();
    const std::string answer = Str(r->get());
    if (answer == "OK") return absl::OkStatus();
    std::vector<std::string> words = absl::StrSplit(answer, ' ');
    size_t i = 0;
    if (words.size() < 2 || !absl::SimpleAtoi(words[1], &i) || i == 0 ||
        i > writes.size()) {
      return StoreError(StoreFault::kOther, "redis", "updating robots",
                        absl::StrCat("unexpected answer `", answer, "`"));
    }
    const RobotWrite& failed = writes[i - 1];
    const std::string& id = failed.robot.robot_id;
    if (words[0] == "GONE") {
      return absl::NotFoundError(absl::StrCat("robot ", id, " is gone"));
    }
    if (words[0] == "AGAIN") {
      return absl::AbortedError(
          absl::StrCat("robot ", id, " was deleted and created again"));
    }
    return absl::AbortedError(absl::StrCat("robot ", id, " is at seq ",
                                           words.size() > 2 ? words[2] : "?", ", not ",
                                           failed.expected_seq));
  }

  absl::Status UpdateRobot(const StoredRobot& robot, uint64_t expected_seq) override {
    return UpdateRobots({RobotWrite{robot, expected_seq}});
  }
  absl::Status DeleteRobot(absl::string_view session_id,
                           absl::string_view robot_id) override {
    absl::StatusOr<Reply> r = Command({"DEL", RobotKey(session_id, robot_id)});
    if (!r.ok()) return r.status();
    return Command({"SREM", Key("robots:", session_id), robot_id}).status();
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobots() override {
    absl::StatusOr<std::vector<StoredSession>> sessions = LoadSessions();
    if (!sessions.ok()) return sessions.status();
    std::vector<StoredRobot> out;
    for (const StoredSession& s : *sessions) {
      absl::StatusOr<std::vector<StoredRobot>> robots = LoadRobotsOf(s.id);
      if (!robots.ok()) return robots.status();
      out.insert(out.end(), robots->begin(), robots->end());
    }
    return out;
  }
  absl::StatusOr<std::vector<StoredRobot>> LoadRobotsOf(
      absl::string_view session_id) override {
    absl::StatusOr<Reply> ids = Command({"SMEMBERS", Key("robots:", session_id)});
    if (!ids.ok()) return ids.status();
    std::vector<std::string> sorted;
    for (size_t i = 0; i < (*ids)->elements; ++i)
      sorted.push_back(Str((*ids)->element[i]));
    std::sort(sorted.begin(), sorted.end());
    std::vector<StoredRobot> out;
    for (const std::string& id : sorted) {
      absl::StatusOr<StoredRobot> r = LoadRobot(session_id, id);
      if (r.ok()) out.push_back(*std::move(r));
    }
    return out;
  }
  absl::StatusOr<StoredRobot> LoadRobot(absl::string_view session_id,
                                        absl::string_view robot_id) override {
    absl::StatusOr<Reply> r = Command(
        {"HMGET", RobotKey(session_id, robot_id), "seq", "mode", "model_state",
         "automaton_state", "rule", "aim", "improved", "last_response", "incarnation"});
    if (!r.ok()) return r.status();
    if ((*r)->elements != 9 || (*r)->element[0]->type == REDIS_REPLY_NIL) {
      return absl::NotFoundError(absl::StrCat("no robot ", robot_id));
    }
    StoredRobot out;
    out.session_id = std::string(session_id);
    out.robot_id = std::string(robot_id);
    std::array<int64_t, 7> v{};
    for (int i = 0; i < 7; ++i) {
      if (!absl::SimpleAtoi(Str((*r)->element[i]), &v[size_t(i)])) {
        return StoreError(StoreFault::kCorrupt, "redis", "loading a robot",
                          absl::StrCat("robot ", robot_id, ": unreadable field"));
      }
    }
    // Robots stored before incarnations have none: incarnation 0.
    if ((*r)->element[8]->type != REDIS_REPLY_NIL &&
        !absl::SimpleAtoi(Str((*r)->element[8]), &out.incarnation)) {
      return StoreError(StoreFault::kCorrupt, "redis", "loading a robot",
                        absl::StrCat("robot ", robot_id, ": unreadable incarnation"));
    }
    out.seq = static_cast<uint64_t>(v[0]);
    out.mode = static_cast<int>(v[1]);
    out.model_state = static_cast<uint32_t>(v[2]);
    out.automaton_state = static_cast<uint32_t>(v[3]);
    out.rule = static_cast<int>(v[4]);
    out.aim = static_cast<int>(v[5]);
    out.improved = v[6] != 0;
    out.last_response = Str((*r)->element[7]);
    return out;
  }

 private:
  static std::string Key(absl::string_view kind, absl::string_view id = "") {
    return absl::StrCat(kPrefix, kind, id);
  }
  static std::string RobotKey(absl::string_view session, absl::string_view robot) {
    return absl::StrCat(kPrefix, "robot:", session, ":", robot);
  }
  static void AppendFields(const StoredRobot& r, std::vector<std::string>& argv) {
    for (auto& [field, value] : std::vector<std::pair<const char*, std::string>>{
             {"incarnation", absl::StrCat(r.incarnation)},
             {"seq", absl::StrCat(r.seq)},
             {"mode", absl::StrCat(r.mode)},
             {"model_state", absl::StrCat(r.model_state)},
             {"automaton_state", absl::StrCat(r.automaton_state)},
             {"rule", absl::StrCat(r.rule)},
             {"aim", absl::StrCat(r.aim)},
             {"improved", r.improved ? "1" : "0"},
             {"last_response", r.last_response}}) {
      argv.emplace_back(field);
      argv.push_back(std::move(value));
    }
  }

  absl::StatusOr<redisContext*> NewConnection() const {
    const timeval timeout{5, 0};
    redisContext* c = redisConnectWithTimeout(host_.c_str(), port_, timeout);
    if (c == nullptr || c->err != 0) {
      const std::string error = c != nullptr ? c->errstr : "out of memory";
      if (c != nullptr) redisFree(c);
      return StoreError(StoreFault::kUnavailable, Address(), "connecting", error);
    }
    redisSetTimeout(c, timeout);
    if (db_ != 0) {
      Reply r(static_cast<redisReply*>(redisCommand(c, "SELECT %d", db_)));
      if (r == nullptr || r->type == REDIS_REPLY_ERROR) {
        const std::string error = r != nullptr ? Str(r.get()) : c->errstr;
        redisFree(c);
        return StoreError(StoreFault::kUnavailable, Address(),
                          absl::StrCat("selecting db ", db_), error);
      }
    }
    return c;
  }

  // A connection for one command: an idle one, a new one while fewer than
  // kMaxConnections are open, else the next one returned. Concurrent calls (handler
  // threads) then wait on Redis in parallel instead of in turn.
  absl::StatusOr<redisContext*> Acquire() {
    {
      absl::MutexLock lock(&mu_);
      auto available = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
        return !idle_.empty() || open_ < kMaxConnections;
      };
      mu_.Await(absl::Condition(&available));
      if (!idle_.empty()) {
        redisContext* c = idle_.back();
        idle_.pop_back();
        return c;
      }
      ++open_;  // reserved; opened below, outside the lock
    }
    absl::StatusOr<redisContext*> c = NewConnection();
    if (!c.ok()) {
      absl::MutexLock lock(&mu_);
      --open_;
    }
    return c;
  }
  void DropIdle() {
    absl::MutexLock lock(&mu_);
    for (redisContext* c : idle_) redisFree(c);
    open_ -= static_cast<int>(idle_.size());
    idle_.clear();
  }
  // Gives a connection back; a broken one (or null) is closed instead.
  void Release(redisContext* c) {
    absl::MutexLock lock(&mu_);
    if (c != nullptr && c->err == 0) {
      idle_.push_back(c);
      return;
    }
    if (c != nullptr) redisFree(c);
    --open_;
  }

  // One command, binary-safe; reconnects once if the connection broke.
  absl::StatusOr<Reply> CommandOf(const std::vector<std::string>& args) {
    return Command(std::vector<absl::string_view>(args.begin(), args.end()));
  }
  absl::StatusOr<Reply> Command(const std::vector<absl::string_view>& args) {
    std::vector<const char*> argv;
    std::vector<size_t> lengths;
    for (absl::string_view a : args) {
      argv.push_back(a.data());
      lengths.push_back(a.size());
    }
    std::string last_error = "not connected";
    for (int attempt = 0; attempt < 2; ++attempt) {
      absl::StatusOr<redisContext*> c = Acquire();
      if (!c.ok()) return c.status();
      Reply r(static_cast<redisReply*>(redisCommandArgv(*c, static_cast<int>(argv.size()),
                                                        argv.data(), lengths.data())));
      if (r == nullptr) {
        // I/O error (Redis restarted, network): the idle connections are most likely
        // broken too. Drop them all and retry once on a fresh connection.
        last_error = (*c)->errstr;
        Release(*c);
        DropIdle();
        continue;
      }
      Release(*c);
      if (r->type == REDIS_REPLY_ERROR) {
        const std::string error = Str(r.get());
        return StoreError(RedisFault(error), Address(), args[0], error);
      }
      return r;
    }
    return StoreError(StoreFault::kUnavailable, Address(), args[0], last_error);
  }

  // Tells this write's own retry from any other writer's (random, 128 bits).
  static std::string WriteToken() {
    thread_local std::mt19937_64 rng{std::random_device{}()};
    return absl::StrCat(absl::Hex(rng(), absl::kZeroPad16),
                        absl::Hex(rng(), absl::kZeroPad16));
  }

  std::string Address() const { return absl::StrCat("redis://", host_, ":", port_); }

  absl::StatusOr<Reply> Script(absl::string_view script,
                               const std::vector<std::string>& keys,
                               const std::vector<std::string>& argv) {
    std::vector<std::string> args = {"EVAL", std::string(script),
                                     absl::StrCat(keys.size())};
    args.insert(args.end(), keys.begin(), keys.end());
    args.insert(args.end(), argv.begin(), argv.end());
    return CommandOf(args);
  }

  const std::string host_;
  const int port_;
  const int db_;

  static constexpr int kMaxConnections = 8;
  absl::Mutex mu_;
  std::vector<redisContext*> idle_ ABSL_GUARDED_BY(mu_);
  int open_ ABSL_GUARDED_BY(mu_) = 0;  // idle, in use, or being opened
};

}  // namespace

absl::StatusOr<std::unique_ptr<SessionStore>> OpenRedisSessionStore(
    absl::string_view url) {
  absl::string_view rest = absl::StripPrefix(url, "redis://");
  int db = 0;
  if (const size_t slash = rest.find('/'); slash != absl::string_view::npos) {
    if (!absl::SimpleAtoi(rest.substr(slash + 1), &db) || db < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("store `", url, "`: bad database number"));
    }
    rest = rest.substr(0, slash);
  }
  const size_t colon = rest.rfind(':');
  int port = 6379;
  if (colon != absl::string_view::npos &&
      !absl::SimpleAtoi(rest.substr(colon + 1), &port)) {
    return absl::InvalidArgumentError(absl::StrCat("store `", url, "`: bad port"));
  }
  const std::string host(colon == absl::string_view::npos ? rest : rest.substr(0, colon));
  if (host.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("store `", url, "`: expected redis://HOST:PORT"));
  }
  auto store = std::make_unique<RedisSessionStore>(host, port, db);
  if (absl::Status s = store->Connect(); !s.ok()) return s;
  return store;
}

}  // namespace opportune::server
