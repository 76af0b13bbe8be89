#include "server/session_manager.h"

#include <algorithm>
#include <chrono>
#include <random>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/automata/dfa_export.h"
#include "core/preferences/preference_export.h"
#include "core/preferences/specification.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "server/decision_proto.h"
#include "server/model_source.h"
#include "server/stored_answer.h"

namespace opportune::server {

using rpc::WithField;
using rpc::WithReason;
namespace {

using planning::Plan;
using preferences::PreferenceAutomaton;

std::string RandomId(absl::string_view prefix) {
  static std::mutex mu;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard<std::mutex> lock(mu);
  return absl::StrCat(prefix, absl::Hex(rng(), absl::kZeroPad16));
}

bool ValidRobotId(absl::string_view id) {
  return !id.empty() && id.size() <= 128 && std::all_of(id.begin(), id.end(), [](char c) {
    return absl::ascii_isalnum(c) || c == '-' || c == '_' || c == '.';
  });
}

absl::Status BadField(absl::Status s, absl::string_view field, absl::string_view reason) {
  return WithReason(WithField(std::move(s), field), reason);
}

absl::Status NotFoundSession(const std::string& id) {
  return WithReason(
      WithField(absl::NotFoundError(absl::StrCat("no session `", QuoteExcerpt(id), "`")),
                "session_id"),
      "SESSION_NOT_FOUND");
}

// The key under which equal specifications share an automaton: the canonical hash,
// plus the outcomes' names, which the automaton's node names show.
std::string SpecificationKey(const preferences::PreferenceOrder& order) {
  std::string key = order.hash();
  for (int i = 0; i < order.size(); ++i)
    absl::StrAppend(&key, "|", order.outcome(i).Label());
  return key;
}

uint64_t PlanBytes(const Plan& plan) {
  // The product (4 bytes per transition, 8 per choice, 12 per state), the choice bit
  // sets, and per state and node a strategy entry and region bits; then the model.
  const planning::Product& p = plan.product();
  const uint64_t k = plan.regions().num_nodes();
  return p.num_transitions() * 4 + p.num_choices() * (8 + 1 + k / 8) +
         p.num_states() * (24 + 5 * k) + plan.model().num_transitions() * 12 +
         plan.model().num_states() * 24;
}

// Replaces inline files by blobs (stored once, shared by every session that uses them).
absl::Status MoveInlineToBlobs(v1::ModelSource& source, SessionStore& store) {
  auto move = [&](v1::Content* c) -> absl::Status {
    if (c->source_case() != v1::Content::kInline) return absl::OkStatus();
    const std::string sha = Sha256Hex(c->inline_());
    if (absl::Status s = store.PutBlob(sha, c->inline_()); !s.ok()) return s;
    c->set_blob_sha256(sha);
    return absl::OkStatus();
  };
  switch (source.format_case()) {
    case v1::ModelSource::kJson:
      return move(source.mutable_json());
    case v1::ModelSource::kGridworld:
      return move(source.mutable_gridworld());
    case v1::ModelSource::kPrism: {
      absl::Status s = move(source.mutable_prism()->mutable_tra());
      if (s.ok()) s = move(source.mutable_prism()->mutable_lab());
      if (s.ok() && source.prism().has_sta())
        s = move(source.mutable_prism()->mutable_sta());
      return s;
    }
    case v1::ModelSource::FORMAT_NOT_SET:
      break;
  }
  return absl::OkStatus();
}

// "NAME:LINE:COLUMN: error: ..." -> line and column (0 when absent).
void ErrorPosition(absl::string_view message, absl::string_view name, int& line,
                   int& column) {
  line = column = 0;
  if (!absl::StartsWith(message, name) || message.size() <= name.size() ||
      message[name.size()] != ':') {
    return;
  }
  std::vector<absl::string_view> parts =
      absl::StrSplit(message.substr(name.size() + 1), absl::MaxSplits(':', 2));
  if (parts.size() >= 2 && absl::SimpleAtoi(parts[0], &line)) {
    if (!absl::SimpleAtoi(parts[1], &column)) column = 0;
  } else {
    line = 0;
  }
}

std::string SpecName(const v1::Specification& spec) {
  return spec.name().empty() ? "specification" : spec.name();
}

}  // namespace

SessionManager::SessionManager(std::unique_ptr<SessionStore> store, ServerLimits limits,
                               Metrics* metrics)
    : store_(std::move(store)),
      limits_(limits),
      metrics_(metrics),
      automata_(limits.automaton_cache_bytes),
      plans_(limits.plan_cache_bytes) {}

absl::StatusOr<std::unique_ptr<SessionManager>> SessionManager::Create(
    std::unique_ptr<SessionStore> store, ServerLimits limits, Metrics* metrics) {
  std::unique_ptr<SessionManager> m(
      new SessionManager(std::move(store), limits, metrics));
  absl::StatusOr<std::vector<StoredSession>> sessions = m->store_->LoadSessions();
  if (!sessions.ok()) return sessions.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = m->store_->LoadRobots();
  if (!robots.ok()) return robots.status();
  absl::MutexLock lock(&m->mu_);
  for (StoredSession& s : *sessions) {
    absl::StatusOr<std::shared_ptr<Session>> session = SessionFromStore(std::move(s));
    if (!session.ok()) return session.status();
    const std::string id = (*session)->id;
    m->sessions_[id] = *std::move(session);
  }
  for (StoredRobot& r : *robots) {
    auto it = m->sessions_.find(r.session_id);
    if (it == m->sessions_.end()) continue;  // the session was deleted
    absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(std::move(r));
    if (!robot.ok()) return robot.status();
    absl::MutexLock session_lock(&it->second->mu);
    it->second->robots[(*robot)->stored.robot_id] = *robot;
    ++m->robots_total_;
  }
  return m;
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::SessionFromStore(
    StoredSession stored) {
  auto session = std::make_shared<Session>();
  session->id = std::move(stored.id);
  session->tenant = std::move(stored.tenant);
  session->created_unix_ms = stored.created_unix_ms;
  if (!session->request.ParseFromString(stored.request)) {
    return absl::DataLossError(
        absl::StrCat("stored session ", session->id, " is unreadable"));
  }
  return session;
}

absl::StatusOr<std::shared_ptr<SessionManager::Robot>> SessionManager::RobotFromStore(
    StoredRobot stored) {
  auto robot = std::make_shared<Robot>();
  absl::MutexLock lock(&robot->mu);
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(stored.last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(stored.robot_id), " is unreadable"));
  }
  robot->last = std::move(last->response);
  robot->last_update = std::move(last->update);
  robot->stored = std::move(stored);
  return robot;
}

absl::StatusOr<bool> SessionManager::HasBlob(const std::string& sha256) {
  return store_->HasBlob(sha256);
}

absl::Status SessionManager::PutBlob(const std::string& sha256, const std::string& data) {
  return store_->PutBlob(sha256, data);
}

absl::StatusOr<SessionManager::Compiled> SessionManager::Compile(
    const v1::Specification& spec, const std::string& field, const StopFn& stop) {
  const std::string name = SpecName(spec);
  // Limits of the implementation (propositions, automaton states, BDD nodes) are
  // RESOURCE_EXHAUSTED / SPECIFICATION_TOO_LARGE; everything else the text's fault.
  auto rejected = [&](const absl::Status& s) {
    return BadField(s, field + ".text",
                    s.code() == absl::StatusCode::kResourceExhausted
                        ? "SPECIFICATION_TOO_LARGE"
                        : "BAD_SPECIFICATION");
  };
  absl::StatusOr<preferences::Specification> parsed =
      preferences::ParseSpecification(spec.text(), name);
  if (!parsed.ok()) return rejected(parsed.status());
  absl::StatusOr<preferences::PreferenceOrder> order =
      preferences::BuildPreferenceOrder(*parsed);
  if (!order.ok()) return rejected(order.status());
  const std::string key = SpecificationKey(*order);
  Compiled c;
  c.automaton = automata_.Find(key);
  if (c.automaton != nullptr &&
      c.automaton->order().canonical_form() == order->canonical_form()) {
    c.cache_hit = true;
    return c;
  }
  // Translation and minimization poll the call's stop: a deadline bounds them too.
  absl::Status stopped;
  automata::TranslateOptions translate;
  if (stop) {
    translate.should_stop = [&] {
      stopped = stop();
      return !stopped.ok();
    };
  }
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> built =
      PreferenceAutomaton::Build(
          std::make_shared<const preferences::PreferenceOrder>(*std::move(order)),
          translate);
  if (!stopped.ok()) {
    return rpc::WithMessageSuffix(stopped, "(while translating the outcomes)");
  }
  if (!built.ok()) return rejected(built.status());
  c.automaton = *built;
  // The DFAs dominate an automaton's size; the lazily expanded tuples grow with use.
  uint64_t bytes = 4096;
  for (int i = 0; i < c.automaton->order().size(); ++i) {
    bytes += static_cast<uint64_t>(c.automaton->outcome_dfa(i).num_states()) * 256;
  }
  automata_.Insert(key, c.automaton, bytes);
  return c;
}

absl::StatusOr<v1::ValidateSpecificationResponse> SessionManager::ValidateSpecification(
    const v1::Specification& spec, const StopFn& stop) {
  v1::ValidateSpecificationResponse out;
  absl::StatusOr<Compiled> c = Compile(spec, "specification", stop);
  // The text's faults are an answer; a stop (deadline, cancellation, drain, the work
  // limit: some of which carry reasons of their own) is the call's status.
  const std::string reason = c.ok() ? "" : rpc::ReasonOf(c.status());
  if (!c.ok() && reason != "BAD_SPECIFICATION" && reason != "SPECIFICATION_TOO_LARGE") {
    return c.status();
  }
  if (!c.ok()) {
    int line = 0;
    int column = 0;
    ErrorPosition(c.status().message(), SpecName(spec), line, column);
    out.set_valid(false);
    out.set_error(BoundedText(c.status().message()));
    out.set_line(line);
    out.set_column(column);
    return out;
  }
  const PreferenceAutomaton& a = *c->automaton;
  out.set_valid(true);
  for (int i = 0; i < a.order().size(); ++i)
    out.add_outcomes(a.order().outcome(i).Label());
  out.set_specification_hash(a.order().hash());
  // Nodes are listed when the full alphabet fits (as the exports show them).
  absl::StatusOr<preferences::PreferenceView> view =
      preferences::ViewPreference(a, size_t{1} << 22);
  if (view.ok()) {
    for (std::string& label : preferences::NodeLabels(*view))
      out.add_nodes(std::move(label));
  }
  return out;
}

absl::StatusOr<SessionManager::Solved> SessionManager::Solve(
    const v1::CreateSessionRequest& request, const ProgressFn& progress,
    const StopFn& stop) {
  const absl::Time start = absl::Now();
  const ReportFn report = [&](absl::string_view phase, double fraction,
                              std::string detail) {
    if (!progress) return;
    v1::Progress p;
    p.set_phase(std::string(phase));
    p.set_fraction(fraction);
    p.set_detail(std::move(detail));
    progress(p);
  };
  const v1::SessionOptions& options = request.options();
  if (options.max_rank() < 0 || options.max_rank() > 64) {
    return BadField(absl::InvalidArgumentError(absl::StrCat(
                        "max_rank ", options.max_rank(), " is outside 0..64")),
                    "options.max_rank", "BAD_OPTIONS");
  }
  if (options.max_product_states() > limits_.max_product_states) {
    return WithReason(
        WithField(absl::ResourceExhaustedError(absl::StrCat(
                      "max_product_states ", options.max_product_states(),
                      " is above this server's limit of ", limits_.max_product_states)),
                  "options.max_product_states"),
        "PRODUCT_TOO_LARGE");
  }
  if (options.plan_from_initial_states() && options.starts_size() > 0) {
    return BadField(absl::InvalidArgumentError(
                        "give either starts or plan_from_initial_states, not both"),
                    "options.starts", "BAD_OPTIONS");
  }
  if (options.mode() < 0 || options.mode() > v1::MODE_ALLOW_POSITIVE) {
    return BadField(
        absl::InvalidArgumentError(absl::StrCat("unknown mode ", options.mode())),
        "options.mode", "BAD_OPTIONS");
  }
  report("loading model", 0.0, "");
  absl::StatusOr<ResolvedModel> resolved =
      ResolveModel(request.model(), *store_, limits_.max_model_bytes);
  if (!resolved.ok()) return resolved.status();
  if (absl::Status s = stop(); !s.ok()) return s;
  report("compiling specification", 0.05, "");
  absl::StatusOr<Compiled> compiled =
      Compile(request.specification(), "specification", stop);
  if (!compiled.ok()) return compiled.status();

  Solved out;
  out.automaton_cache_hit = compiled->cache_hit;
  out.model_sha256 = resolved->sha256;
  const std::string key =
      absl::StrCat(resolved->sha256, "|", SpecificationKey(compiled->automaton->order()),
                   "|", options.plan_from_initial_states() ? "initial" : "listed", ":",
                   absl::StrJoin(options.starts(), ";"), "|rank:", options.max_rank());
  out.plan = plans_.Find(key);
  const uint64_t max_states = options.max_product_states() != 0
                                  ? options.max_product_states()
                                  : limits_.max_product_states;
  // A cached or shared solution obeys the same limit as a fresh one would.
  auto within_limit = [&](const Plan& plan) -> absl::Status {
    if (plan.product().num_states() <= max_states) return absl::OkStatus();
    return WithReason(
        WithField(absl::ResourceExhaustedError(absl::StrCat(
                      "the product has ", plan.product().num_states(),
                      " states, more than max_product_states = ", max_states)),
                  "options.max_product_states"),
        "PRODUCT_TOO_LARGE");
  };
  if (out.plan != nullptr) {
    if (absl::Status s = within_limit(*out.plan); !s.ok()) return s;
    out.plan_cache_hit = true;
    report("done", 1.0, "from the plan cache");
    if (metrics_ != nullptr) metrics_->ObserveSolve(0, true);
    return out;
  }
  bool shared = false;
  absl::StatusOr<std::shared_ptr<const Plan>> plan = solving_.Do(
      key,
      [&] {
        return SolvePlan(*std::move(resolved), *compiled, options, max_states,
                         limits_.solver_threads, report, stop);
      },
      [&, waiting = false]() mutable {
        if (!waiting) report("waiting for an identical solve", 0.1, "");
        waiting = true;
        return stop();
      },
      &shared);
  if (!plan.ok()) return plan.status();
  out.plan = *std::move(plan);
  out.seconds = absl::ToDoubleSeconds(absl::Now() - start);
  if (shared) {  // solved once for all concurrent identical requests
    if (absl::Status s = within_limit(*out.plan); !s.ok()) return s;
    out.plan_cache_hit = true;
    report("done", 1.0, "shared with an identical solve");
    if (metrics_ != nullptr) metrics_->ObserveSolve(0, true);
    return out;
  }
  plans_.Insert(key, out.plan, PlanBytes(*out.plan));
  if (metrics_ != nullptr) metrics_->ObserveSolve(out.seconds, false);
  return out;
}

absl::StatusOr<std::shared_ptr<const Plan>> SessionManager::SolvePlan(
    ResolvedModel resolved, const Compiled& compiled, const v1::SessionOptions& options,
    uint64_t max_states, int threads, const ReportFn& report, const StopFn& stop) {
  absl::StatusOr<mdp::Mdp> parsed =
      ParseModel(resolved, stop, limits_.max_model_memory_bytes);
  if (!parsed.ok()) return parsed.status();
  auto model = std::make_shared<const mdp::Mdp>(*std::move(parsed));
  resolved = ResolvedModel();  // the text is parsed: free it before the product grows
  report("model loaded", 0.1,
         absl::StrCat(model->num_states(), " states, ", model->num_transitions(),
                      " transitions"));

  // A proposition the model lacks is the specification's mismatch with this model.
  for (const std::string& p : compiled.automaton->propositions()) {
    if (model->proposition_index(p) < 0) {
      return BadField(
          absl::InvalidArgumentError(absl::StrCat(
              "the specification uses proposition `", QuoteExcerpt(p),
              "`, which the model does not declare (it has ",
              QuoteExcerpt(absl::StrJoin(model->propositions(), ", "), 200), ")")),
          "specification.text", "UNKNOWN_PROPOSITION");
    }
  }
  planning::SolveOptions solve;
  for (int i = 0; i < options.starts_size(); ++i) {
    absl::StatusOr<mdp::StateIndex> s = mdp::ParseState(*model, options.starts(i));
    if (!s.ok()) {
      return BadField(absl::InvalidArgumentError(s.status().message()),
                      absl::StrCat("options.starts[", i, "]"), "BAD_STATE");
    }
    solve.starts.push_back(*s);
  }
  if (solve.starts.empty() && !options.plan_from_initial_states()) {
    solve.starts.resize(model->num_states());
    for (mdp::StateIndex s = 0; s < model->num_states(); ++s) solve.starts[s] = s;
  }
  solve.max_product_states = max_states;
  solve.max_rank = options.max_rank() != 0 ? options.max_rank() : 8;
  solve.threads = threads;
  absl::Status stopped;
  solve.should_stop = [&] {
    stopped = stop();
    return !stopped.ok();
  };
  solve.progress = [&](absl::string_view phase, double fraction) {
    report(phase, 0.1 + 0.9 * fraction, "");
  };
  absl::StatusOr<std::shared_ptr<const Plan>> plan =
      Plan::Solve(model, compiled.automaton, solve);
  if (!stopped.ok()) return stopped;
  if (!plan.ok() && plan.status().code() == absl::StatusCode::kResourceExhausted) {
    return WithReason(WithField(plan.status(), "options.max_product_states"),
                      "PRODUCT_TOO_LARGE");
  }
  return plan;
}

v1::Session SessionManager::Summarize(const Solved& solved, planning::Mode mode) {
  const Plan& plan = *solved.plan;
  v1::Session summary;
  summary.set_model_sha256(solved.model_sha256);
  summary.set_specification_hash(plan.automaton().order().hash());
  v1::Sizes* sizes = summary.mutable_sizes();
  sizes->set_model_states(plan.model().num_states());
  sizes->set_model_transitions(plan.model().num_transitions());
  sizes->set_product_states(plan.product().num_states());
  sizes->set_product_transitions(plan.product().num_transitions());
  sizes->set_preference_nodes(plan.regions().num_nodes());
  sizes->set_automaton_states(plan.automaton().num_states());
  for (int n = 0; n < plan.regions().num_nodes(); ++n) {
    v1::PreferenceNodeInfo* node = summary.add_nodes();
    node->set_id(n);
    node->set_name(plan.NodeName(n));
    for (int m = 0; m < plan.regions().num_nodes(); ++m) {
      if (plan.regions().Better(m, n)) node->add_better(m);
    }
  }
  for (mdp::StateIndex s : plan.model().initial_states()) {
    planning::Executor executor(solved.plan, mode);
    absl::StatusOr<planning::Decision> d = executor.Start(s);
    if (!d.ok()) continue;  // not among the session's starts
    v1::StartSummary* start = summary.add_initial();
    start->set_state(plan.model().StateName(s));
    for (int n : d->mp) start->add_securable(plan.NodeName(n));
    start->set_rule(RuleToProto(d->rule));
    start->set_action(d->action);
    start->set_guaranteed(d->guaranteed);
    start->set_possible(d->possible);
  }
  summary.set_automaton_cache_hit(solved.automaton_cache_hit);
  summary.set_plan_cache_hit(solved.plan_cache_hit);
  for (const planning::PhaseTime& p : plan.phases()) {
    v1::PhaseTime* phase = summary.add_phases();
    phase->set_phase(p.phase);
    phase->set_seconds(p.seconds);
  }
  summary.set_solve_seconds(solved.seconds);
  return summary;
}

v1::Session SessionManager::Describe(const Session& session) {
  absl::MutexLock lock(&session.mu);
  v1::Session out = session.summary;
  out.set_id(session.id);
  out.set_tenant(session.tenant);
  out.set_display_name(session.request.display_name());
  *out.mutable_options() = session.request.options();
  out.set_created_unix_ms(session.created_unix_ms);
  out.set_solved(session.plan != nullptr);
  out.set_robots(static_cast<int32_t>(session.robots.size()));
  return out;
}

absl::StatusOr<v1::Session> SessionManager::CreateSession(
    const std::string& tenant, const v1::CreateSessionRequest& request,
    const ProgressFn& progress, const StopFn& stop) {
  if (num_sessions() >= limits_.max_sessions) {
    return WithReason(absl::ResourceExhaustedError(absl::StrCat(
                          "this server holds its limit of ", limits_.max_sessions,
                          " sessions; delete some first")),
                      "TOO_MANY_SESSIONS");
  }
  absl::StatusOr<Solved> solved = Solve(request, progress, stop);
  if (!solved.ok()) return solved.status();

  auto session = std::make_shared<Session>();
  session->id = RandomId("s-");
  session->tenant = tenant;
  session->created_unix_ms = absl::ToUnixMillis(absl::Now());
  session->request = request;
  if (absl::Status s = MoveInlineToBlobs(*session->request.mutable_model(), *store_);
      !s.ok()) {
    return s;
  }

  const v1::Session summary = Summarize(*solved, ModeOf(*session, v1::MODE_UNSPECIFIED));
  {
    absl::MutexLock lock(&session->mu);
    session->plan = solved->plan;
    session->summary = summary;
  }
  StoredSession stored{session->id, tenant, session->created_unix_ms,
                       session->request.SerializeAsString()};
  if (absl::Status s = store_->PutSession(stored); !s.ok()) return s;
  {
    absl::MutexLock lock(&mu_);
    sessions_[session->id] = session;
  }
  return Describe(*session);
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::FindSession(
    const std::string& tenant, const std::string& id, bool confirm) {
  std::shared_ptr<Session> found;
  {
    absl::ReaderMutexLock lock(&mu_);
    auto it = sessions_.find(id);
    if (it != sessions_.end()) found = it->second;
  }
  if (found != nullptr && confirm && store_->shared() && found->tenant == tenant) {
    absl::StatusOr<StoredSession> stored = store_->LoadSession(id);
    if (!stored.ok()) {
      if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
      Forget(*found);  // deleted through another replica
      return NotFoundSession(id);
    }
  }
  if (found == nullptr && store_->shared()) {
    absl::StatusOr<std::shared_ptr<Session>> adopted = Adopt(id);
    if (!adopted.ok() && adopted.status().code() != absl::StatusCode::kNotFound) {
      return adopted.status();
    }
    if (adopted.ok()) found = *adopted;
  }
  // Another tenant's session is reported exactly like a missing one.
  if (found == nullptr || found->tenant != tenant) return NotFoundSession(id);
  return found;
}

absl::StatusOr<std::shared_ptr<SessionManager::Session>> SessionManager::Adopt(
    const std::string& id) {
  absl::StatusOr<StoredSession> stored = store_->LoadSession(id);
  if (!stored.ok()) return stored.status();
  absl::StatusOr<std::vector<StoredRobot>> robots = store_->LoadRobotsOf(id);
  if (!robots.ok()) return robots.status();
  absl::StatusOr<std::shared_ptr<Session>> adopted = SessionFromStore(*std::move(stored));
  if (!adopted.ok()) return adopted.status();
  std::shared_ptr<Session> session = *std::move(adopted);
  for (StoredRobot& r : *robots) {
    absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(std::move(r));
    if (!robot.ok()) return robot.status();
    absl::MutexLock session_lock(&session->mu);
    session->robots[(*robot)->stored.robot_id] = *robot;
  }
  absl::MutexLock lock(&mu_);
  auto [it, inserted] = sessions_.try_emplace(id, session);
  if (inserted) {
    absl::MutexLock session_lock(&session->mu);
    robots_total_ += session->robots.size();
  }
  return it->second;  // another thread may have adopted it first
}

uint64_t SessionManager::num_sessions() const {
  absl::ReaderMutexLock lock(&mu_);
  return sessions_.size();
}

absl::StatusOr<std::shared_ptr<const Plan>> SessionManager::EnsurePlan(
    Session& session, const StopFn& stop) {
  {
    absl::MutexLock lock(&session.mu);
    if (session.plan != nullptr) return session.plan;
  }
  absl::MutexLock solve_lock(&session.solve_mu);
  {
    absl::MutexLock lock(&session.mu);
    if (session.plan != nullptr) return session.plan;  // solved while we waited
  }
  absl::StatusOr<Solved> solved = Solve(session.request, nullptr, stop);
  if (!solved.ok()) {
    return absl::Status(
        solved.status().code(),
        absl::StrCat("rebuilding session ", session.id, ": ", solved.status().message()));
  }
  const v1::Session summary = Summarize(*solved, ModeOf(session, v1::MODE_UNSPECIFIED));
  absl::MutexLock lock(&session.mu);
  session.plan = solved->plan;
  session.summary = summary;
  return session.plan;
}

absl::StatusOr<v1::Session> SessionManager::GetSession(const std::string& tenant,
                                                       const std::string& id) {
  absl::StatusOr<std::shared_ptr<Session>> s = FindSession(tenant, id);
  if (!s.ok()) return s.status();
  return Describe(**s);
}

absl::StatusOr<std::vector<v1::Session>> SessionManager::ListSessions(
    const std::string& tenant) {
  std::vector<std::shared_ptr<Session>> mine;
  {
    absl::ReaderMutexLock lock(&mu_);
    for (const auto& [id, s] : sessions_) {
      if (s->tenant == tenant) mine.push_back(s);
    }
  }
  if (store_->shared()) {
    // The store is the truth: sessions created through other replicas are listed
    // (as stored: not solved here), those deleted elsewhere are forgotten.
    absl::StatusOr<std::vector<StoredSession>> stored = store_->LoadSessions();
    if (!stored.ok()) return stored.status();
    absl::flat_hash_map<std::string, std::shared_ptr<Session>> held;
    for (std::shared_ptr<Session>& s : mine) held[s->id] = std::move(s);
    mine.clear();
    for (StoredSession& st : *stored) {
      if (st.tenant != tenant) continue;
      auto it = held.find(st.id);
      if (it != held.end()) {
        mine.push_back(std::move(it->second));
        held.erase(it);
        continue;
      }
      absl::StatusOr<std::vector<StoredRobot>> robots = store_->LoadRobotsOf(st.id);
      if (!robots.ok()) return robots.status();
      absl::StatusOr<std::shared_ptr<Session>> other = SessionFromStore(std::move(st));
      if (!other.ok()) return other.status();
      for (StoredRobot& r : *robots) {
        absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(std::move(r));
        if (!robot.ok()) return robot.status();
        absl::MutexLock lock(&(*other)->mu);
        (*other)->robots[(*robot)->stored.robot_id] = *robot;
      }
      mine.push_back(*std::move(other));  // described, not adopted
    }
    for (auto& [id, gone] : held) Forget(*gone);
  }
  std::sort(mine.begin(), mine.end(),
            [](const auto& a, const auto& b) { return a->id < b->id; });
  std::vector<v1::Session> out;
  out.reserve(mine.size());
  for (const auto& s : mine) out.push_back(Describe(*s));
  return out;
}

void SessionManager::Forget(Session& session) {
  size_t robots = 0;
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return;
    session.deleted = true;
    robots = session.robots.size();
  }
  robots_total_ -= robots;
  absl::MutexLock lock(&mu_);
  sessions_.erase(session.id);
}

absl::Status SessionManager::DeleteSession(const std::string& tenant,
                                           const std::string& id) {
  absl::StatusOr<std::shared_ptr<Session>> s = FindSession(tenant, id);
  if (!s.ok()) return s.status();
  if (absl::Status st = store_->DeleteSession(id); !st.ok()) return st;
  Forget(**s);
  return absl::OkStatus();
}

planning::Mode SessionManager::ModeOf(const Session& session, int requested) {
  const int mode =
      requested != v1::MODE_UNSPECIFIED ? requested : session.request.options().mode();
  return mode == v1::MODE_ALLOW_POSITIVE ? planning::Mode::kAllowPositive
                                         : planning::Mode::kAlmostSureOnly;
}

absl::StatusOr<std::shared_ptr<SessionManager::Robot>> SessionManager::FindRobot(
    Session& session, const std::string& robot_id) {
  {
    absl::MutexLock lock(&session.mu);
    auto it = session.robots.find(robot_id);
    if (it != session.robots.end()) return it->second;
  }
  if (store_->shared()) {  // created through another replica?
    absl::StatusOr<StoredRobot> stored = store_->LoadRobot(session.id, robot_id);
    if (stored.ok()) {
      absl::StatusOr<std::shared_ptr<Robot>> robot = RobotFromStore(*std::move(stored));
      if (!robot.ok()) return robot.status();
      absl::MutexLock lock(&session.mu);
      auto [it, inserted] = session.robots.try_emplace(robot_id, *robot);
      if (inserted) ++robots_total_;
      return it->second;
    }
    if (stored.status().code() != absl::StatusCode::kNotFound) return stored.status();
  }
  return WithReason(WithField(absl::NotFoundError(
                                  absl::StrCat("session ", session.id, " has no robot `",
                                               QuoteExcerpt(robot_id), "`")),
                              "robot_id"),
                    "ROBOT_NOT_FOUND");
}

absl::StatusOr<SessionManager::FreshStart> SessionManager::StartAt(
    Session& session, const std::string& state, int mode, const StopFn& stop) {
  if (mode < 0 || mode > v1::MODE_ALLOW_POSITIVE) {
    return BadField(absl::InvalidArgumentError(absl::StrCat("unknown mode ", mode)),
                    "mode", "BAD_OPTIONS");
  }
  absl::StatusOr<std::shared_ptr<const Plan>> plan = EnsurePlan(session, stop);
  if (!plan.ok()) return plan.status();
  absl::StatusOr<mdp::StateIndex> s = mdp::ParseState((*plan)->model(), state);
  if (!s.ok()) {
    return BadField(absl::InvalidArgumentError(s.status().message()), "state",
                    "BAD_STATE");
  }
  planning::Executor executor(*plan, ModeOf(session, mode));
  absl::StatusOr<planning::Decision> d = executor.Start(*s);
  if (!d.ok()) {
    return BadField(absl::FailedPreconditionError(absl::StrCat(
                        "state ", (*plan)->model().StateName(*s),
                        " is not among the session's starts: ", d.status().message())),
                    "state", "STATE_NOT_PLANNED");
  }
  return FreshStart{*std::move(plan), std::move(executor), *std::move(d)};
}

absl::StatusOr<v1::Robot> SessionManager::CreateRobot(
    const std::string& tenant, const v1::CreateRobotRequest& request,
    const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<Session>> found =
      FindSession(tenant, request.session_id());
  if (!found.ok()) return found.status();
  Session& session = **found;
  std::string robot_id =
      request.robot_id().empty() ? RandomId("robot-") : request.robot_id();
  if (!ValidRobotId(robot_id)) {
    return BadField(absl::InvalidArgumentError(
                        "robot ids are 1 to 128 letters, digits, '-', '_' or '.'"),
                    "robot_id", "BAD_ROBOT_ID");
  }
  absl::StatusOr<FreshStart> start =
      StartAt(session, request.state(), request.mode(), stop);
  if (!start.ok()) return start.status();
  const std::shared_ptr<const Plan>& plan = start->plan;
  const planning::Decision& d = start->decision;
  auto robot = std::make_shared<Robot>();
  absl::MutexLock robot_lock(&robot->mu);
  StoredRobot& r = robot->stored;
  r.session_id = session.id;
  r.robot_id = robot_id;
  r.seq = 0;
  r.mode = request.mode();
  r.model_state = d.model_state;
  r.automaton_state = d.automaton_state;
  r.rule = static_cast<int>(d.rule);
  r.aim = d.aim;
  r.improved = d.improved;
  robot->last.set_session_id(session.id);
  robot->last.set_robot_id(robot_id);
  robot->last.set_seq(0);
  *robot->last.mutable_decision() = DecisionToProto(*plan, d);
  r.last_response = EncodeStoredAnswer(robot->last, "");
  robot->executor = std::make_unique<planning::Executor>(std::move(start->executor));
  {
    absl::MutexLock lock(&session.mu);
    if (session.deleted) return NotFoundSession(session.id);
    if (session.robots.count(robot_id) != 0) {
      return BadField(absl::AlreadyExistsError(absl::StrCat("session ", session.id,
                                                            " already has a robot `",
                                                            QuoteExcerpt(robot_id), "`")),
                      "robot_id", "ROBOT_EXISTS");
    }
    if (session.robots.size() >= limits_.max_robots_per_session) {
      return WithReason(absl::ResourceExhaustedError(
                            absl::StrCat("session ", session.id, " holds its limit of ",
                                         limits_.max_robots_per_session, " robots")),
                        "TOO_MANY_ROBOTS");
    }
    if (absl::Status st = store_->CreateRobot(r); !st.ok()) {
      return st.code() == absl::StatusCode::kAlreadyExists  // created by another replica
                 ? BadField(st, "robot_id", "ROBOT_EXISTS")
                 : st;
    }
    session.robots[robot_id] = robot;
  }
  ++robots_total_;
  v1::Robot out;
  out.set_session_id(session.id);
  out.set_robot_id(robot_id);
  out.set_seq(0);
  out.set_mode(static_cast<v1::Mode>(r.mode));
  *out.mutable_decision() = robot->last.decision();
  return out;
}

absl::StatusOr<v1::Robot> SessionManager::GetRobot(const std::string& tenant,
                                                   const std::string& session_id,
                                                   const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  return RobotView(**session, robot_id);
}

absl::StatusOr<v1::Robot> SessionManager::RobotView(Session& session,
                                                    const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Robot>> robot = FindRobot(session, robot_id);
  if (!robot.ok()) return robot.status();
  absl::MutexLock lock(&(*robot)->mu);
  if (store_->shared()) {  // another replica may have moved it: the store knows
    if (absl::Status s = RefreshRobot(session, **robot); !s.ok()) return s;
  }
  v1::Robot out;
  out.set_session_id(session.id);
  out.set_robot_id(robot_id);
  out.set_seq((*robot)->stored.seq);
  out.set_mode(static_cast<v1::Mode>((*robot)->stored.mode));
  *out.mutable_decision() = (*robot)->last.decision();
  return out;
}

absl::StatusOr<std::vector<v1::Robot>> SessionManager::ListRobots(
    const std::string& tenant, const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  std::vector<std::string> ids;
  if (store_->shared()) {  // robots added through other replicas too
    absl::StatusOr<std::vector<StoredRobot>> stored = store_->LoadRobotsOf(session_id);
    if (!stored.ok()) return stored.status();
    for (const StoredRobot& r : *stored) ids.push_back(r.robot_id);
  } else {
    absl::MutexLock lock(&(*session)->mu);
    for (const auto& [id, r] : (*session)->robots) ids.push_back(id);
  }
  std::sort(ids.begin(), ids.end());
  std::vector<v1::Robot> out;
  for (const std::string& id : ids) {
    absl::StatusOr<v1::Robot> r = RobotView(**session, id);
    if (r.ok()) out.push_back(*std::move(r));  // skips robots deleted meanwhile
  }
  return out;
}

absl::Status SessionManager::DeleteRobot(const std::string& tenant,
                                         const std::string& session_id,
                                         const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  // Found as GetRobot and Act find it: a robot another replica created is in the store.
  absl::StatusOr<std::shared_ptr<Robot>> robot = FindRobot(**session, robot_id);
  if (!robot.ok()) return robot.status();
  if (absl::Status s = store_->DeleteRobot(session_id, robot_id); !s.ok()) return s;
  absl::MutexLock lock(&(*session)->mu);
  if ((*session)->robots.erase(robot_id) != 0) --robots_total_;
  return absl::OkStatus();
}

absl::Status SessionManager::EnsureExecutor(Session& session, Robot& robot,
                                            const StopFn& stop) {
  if (robot.executor != nullptr) return absl::OkStatus();
  absl::StatusOr<std::shared_ptr<const Plan>> plan = EnsurePlan(session, stop);
  if (!plan.ok()) return plan.status();
  auto executor =
      std::make_unique<planning::Executor>(*plan, ModeOf(session, robot.stored.mode));
  const StoredRobot& r = robot.stored;
  absl::StatusOr<planning::Decision> d =
      executor->Restore(r.model_state, r.automaton_state,
                        static_cast<planning::Rule>(r.rule), r.aim, r.improved);
  if (!d.ok()) {
    return absl::DataLossError(absl::StrCat(
        "robot ", r.robot_id, " cannot be restored: ", d.status().message()));
  }
  robot.executor = std::move(executor);
  return absl::OkStatus();
}

absl::StatusOr<v1::ActionResponse> SessionManager::Act(
    const std::string& tenant, const v1::GetActionRequest& request, const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<Session>> found =
      FindSession(tenant, request.session_id(), /*confirm=*/request.robot_id().empty());
  if (!found.ok()) return found.status();
  Session& session = **found;
  if (request.robot_id().empty()) {  // stateless: a fresh start at the state
    absl::StatusOr<FreshStart> start =
        StartAt(session, request.state(), request.mode(), stop);
    if (!start.ok()) return start.status();
    v1::ActionResponse out;
    out.set_session_id(session.id);
    *out.mutable_decision() = DecisionToProto(*start->plan, start->decision);
    return out;
  }
  if (request.mode() < 0 || request.mode() > v1::MODE_ALLOW_POSITIVE) {
    return BadField(
        absl::InvalidArgumentError(absl::StrCat("unknown mode ", request.mode())), "mode",
        "BAD_OPTIONS");
  }

  absl::StatusOr<std::shared_ptr<Robot>> found_robot =
      FindRobot(session, request.robot_id());
  if (!found_robot.ok()) return found_robot.status();
  Robot& robot = **found_robot;
  absl::MutexLock lock(&robot.mu);
  for (int attempt = 0;; ++attempt) {
    absl::StatusOr<v1::ActionResponse> out = ApplyUpdate(session, robot, request, stop);
    // Another replica moved the robot first (shared store): read it again and decide
    // on the fresh state (a replay, a stale or a skipped update, or this step again).
    if (out.ok() || !store_->shared() || attempt == 3 ||
        (out.status().code() != absl::StatusCode::kAborted &&
         out.status().code() != absl::StatusCode::kNotFound)) {
      return out;
    }
    if (absl::Status s = RefreshRobot(session, robot); !s.ok()) return s;
  }
}

std::vector<absl::StatusOr<v1::ActionResponse>> SessionManager::ActBatch(
    const std::string& tenant, const std::vector<v1::GetActionRequest>& requests,
    const StopFn& stop) {
  std::vector<absl::StatusOr<v1::ActionResponse>> out;
  out.reserve(requests.size());
  const absl::Status committed = store_->WriteGroup([&] {
    for (const v1::GetActionRequest& r : requests) out.push_back(Act(tenant, r, stop));
  });
  if (committed.ok()) return out;
  // Nothing of the group is stored: its applied updates fail, and their robots go
  // back to what the store holds.
  for (size_t i = 0; i < out.size(); ++i) {
    if (!out[i].ok() || out[i]->replayed()) continue;
    out[i] = committed;
    absl::StatusOr<std::shared_ptr<Session>> session =
        FindSession(tenant, requests[i].session_id(), /*confirm=*/false);
    if (!session.ok()) continue;
    absl::StatusOr<std::shared_ptr<Robot>> robot =
        FindRobot(**session, requests[i].robot_id());
    if (!robot.ok()) continue;
    absl::MutexLock lock(&(*robot)->mu);
    RefreshRobot(**session, **robot).IgnoreError();
  }
  // Another replica moved or deleted one of the robots: decide the batch again one
  // update at a time, each resolving its own conflict as a single update does
  // (replayed, stale, or applied on the fresh state).
  if (store_->shared() && (committed.code() == absl::StatusCode::kAborted ||
                           committed.code() == absl::StatusCode::kNotFound)) {
    for (size_t i = 0; i < out.size(); ++i) out[i] = Act(tenant, requests[i], stop);
  }
  return out;
}

absl::Status SessionManager::RefreshRobot(Session& session, Robot& robot) {
  absl::StatusOr<StoredRobot> fresh =
      store_->LoadRobot(robot.stored.session_id, robot.stored.robot_id);
  if (!fresh.ok()) {
    if (fresh.status().code() == absl::StatusCode::kNotFound) {  // deleted elsewhere
      absl::MutexLock lock(&session.mu);
      if (session.robots.erase(robot.stored.robot_id) != 0) --robots_total_;
      return WithReason(WithField(absl::NotFoundError(absl::StrCat(
                                      "session ", session.id, " has no robot `",
                                      robot.stored.robot_id, "`")),
                                  "robot_id"),
                        "ROBOT_NOT_FOUND");
    }
    return fresh.status();
  }
  if (fresh->seq == robot.stored.seq) return absl::OkStatus();
  absl::StatusOr<StoredAnswer> last = DecodeStoredAnswer(fresh->last_response);
  if (!last.ok()) {
    return absl::DataLossError(
        absl::StrCat("stored robot ", QuoteExcerpt(fresh->robot_id), " is unreadable"));
  }
  robot.stored = *std::move(fresh);
  robot.last = std::move(last->response);
  robot.last_update = std::move(last->update);
  robot.executor.reset();  // restored from the fresh state when next needed
  return absl::OkStatus();
}

absl::StatusOr<v1::ActionResponse> SessionManager::ApplyUpdate(
    Session& session, Robot& robot, const v1::GetActionRequest& request,
    const StopFn& stop) {
  const uint64_t current = robot.stored.seq;
  auto expected = [current] {  // the metadata of sequence errors (built only for them)
    return std::vector<std::pair<std::string, std::string>>{
        {"expected_seq", absl::StrCat(current + 1)},
        {"current_seq", absl::StrCat(current)}};
  };
  if (request.seq() == current) {  // a retry of the last update: the same answer
    if (!robot.last_update.empty() && robot.last_update != UpdateFingerprint(request)) {
      return WithReason(
          WithField(absl::FailedPreconditionError(absl::StrCat(
                        "update ", current, " of robot ", robot.stored.robot_id,
                        " was applied with another state, action or resync flag: a "
                        "retry repeats the update exactly; a new update takes seq ",
                        current + 1)),
                    "seq"),
          "SEQUENCE_REUSED", expected());
    }
    v1::ActionResponse replay = robot.last;
    replay.set_replayed(true);
    return replay;
  }
  if (request.seq() < current) {
    return WithReason(
        WithField(absl::FailedPreconditionError(absl::StrCat(
                      "stale update: robot ", robot.stored.robot_id,
                      " has applied update ", current, "; send seq ", current + 1)),
                  "seq"),
        "STALE_SEQUENCE", expected());
  }
  if (request.seq() > current + 1) {
    return WithReason(WithField(absl::FailedPreconditionError(absl::StrCat(
                                    "update ", request.seq(), " skips ahead: robot ",
                                    robot.stored.robot_id, " expects seq ", current + 1)),
                                "seq"),
                      "SKIPPED_SEQUENCE", expected());
  }
  if (absl::Status s = EnsureExecutor(session, robot, stop); !s.ok()) return s;
  const Plan& plan = robot.executor->plan();
  absl::StatusOr<mdp::StateIndex> next = mdp::ParseState(plan.model(), request.state());
  if (!next.ok()) {
    return BadField(absl::InvalidArgumentError(next.status().message()), "state",
                    "BAD_STATE");
  }
  // Step a copy: the robot changes only once the update is stored.
  planning::Executor stepped = *robot.executor;
  absl::StatusOr<planning::Decision> d;
  if (request.resync()) {
    const uint32_t q = plan.Step(robot.stored.automaton_state, *next);
    d = stepped.Resync(*next, q);
    if (!d.ok()) {
      return BadField(absl::FailedPreconditionError(absl::StrCat(
                          "cannot resynchronise at ", plan.model().StateName(*next), ": ",
                          d.status().message())),
                      "state", "STATE_NOT_PLANNED");
    }
  } else {
    d = stepped.Observe(*next, request.action());
  }
  if (!d.ok()) {
    const bool impossible = d.status().code() == absl::StatusCode::kFailedPrecondition;
    return BadField(d.status(), impossible ? "state" : "action",
                    impossible ? "IMPOSSIBLE_OBSERVATION" : "BAD_ACTION");
  }
  StoredRobot r = robot.stored;
  r.seq = request.seq();
  r.model_state = d->model_state;
  r.automaton_state = d->automaton_state;
  r.rule = static_cast<int>(d->rule);
  r.aim = d->aim;
  r.improved = d->improved;
  v1::ActionResponse out;
  out.set_session_id(session.id);
  out.set_robot_id(r.robot_id);
  out.set_seq(r.seq);
  *out.mutable_decision() = DecisionToProto(plan, *d);
  std::string fingerprint = UpdateFingerprint(request);
  r.last_response = EncodeStoredAnswer(out, fingerprint);
  if (absl::Status s = store_->UpdateRobot(r, current); !s.ok()) {
    return s.code() == absl::StatusCode::kAborted ? WithReason(s, "CONCURRENT_UPDATE")
                                                  : s;
  }
  robot.stored = std::move(r);
  *robot.executor = std::move(stepped);
  robot.last = out;
  robot.last_update = std::move(fingerprint);
  return out;
}

absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>>
SessionManager::SessionAutomaton(const std::string& tenant,
                                 const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<Session>> session = FindSession(tenant, session_id);
  if (!session.ok()) return session.status();
  absl::StatusOr<Compiled> compiled =
      Compile((*session)->request.specification(), "specification");
  if (!compiled.ok()) return compiled.status();
  return compiled->automaton;
}

absl::StatusOr<v1::ExportAutomatonResponse> SessionManager::ExportAutomaton(
    const std::string& tenant, const v1::ExportAutomatonRequest& request) {
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> automaton =
      SessionAutomaton(tenant, request.session_id());
  if (!automaton.ok()) return automaton.status();
  const PreferenceAutomaton& a = **automaton;
  v1::ExportAutomatonResponse out;
  preferences::PreferenceFormat format = preferences::PreferenceFormat::kAutomatonDot;
  switch (request.format()) {
    case v1::EXPORT_FORMAT_HOA:  // the outcomes' DFAs: no expansion needed
      for (int i = 0; i < a.order().size(); ++i) {
        out.mutable_content()->append(automata::ToHoa(a.outcome_dfa(i)));
      }
      out.set_media_type("text/x-hoa");
      return out;
    case v1::EXPORT_FORMAT_GRAPH:
      format = preferences::PreferenceFormat::kGraphDot;
      break;
    case v1::EXPORT_FORMAT_JSON:
      format = preferences::PreferenceFormat::kJson;
      break;
    case v1::EXPORT_FORMAT_UNSPECIFIED:
    case v1::EXPORT_FORMAT_DOT:
      break;
    default:
      return BadField(absl::InvalidArgumentError(
                          absl::StrCat("unknown export format ", request.format())),
                      "format", "BAD_FORMAT");
  }
  absl::StatusOr<preferences::PreferenceView> view = preferences::ViewPreference(a);
  if (!view.ok()) return WithReason(view.status(), "AUTOMATON_TOO_LARGE");
  out.set_content(preferences::Render(*view, format));
  out.set_media_type(format == preferences::PreferenceFormat::kJson
                         ? "application/json"
                         : "text/vnd.graphviz");
  return out;
}

absl::StatusOr<v1::CompareOutcomesResponse> SessionManager::CompareOutcomes(
    const std::string& tenant, const v1::CompareOutcomesRequest& request) {
  absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>> automaton =
      SessionAutomaton(tenant, request.session_id());
  if (!automaton.ok()) return automaton.status();
  const preferences::PreferenceOrder& order = (*automaton)->order();
  auto to_set = [&](const google::protobuf::RepeatedPtrField<std::string>& names,
                    absl::string_view field) -> absl::StatusOr<preferences::OutcomeSet> {
    preferences::OutcomeSet set = 0;
    for (int k = 0; k < names.size(); ++k) {
      int found = -1;
      for (int i = 0; i < order.size() && found < 0; ++i) {
        for (const std::string& n : order.outcome(i).names) {
          if (n == names[k]) found = i;
        }
      }
      if (found < 0) {
        return BadField(absl::InvalidArgumentError(absl::StrCat(
                            "`", names[k], "` is not an outcome of the specification")),
                        absl::StrCat(field, "[", k, "]"), "UNKNOWN_OUTCOME");
      }
      set |= preferences::OutcomeSet{1} << found;
    }
    return set;
  };
  absl::StatusOr<preferences::OutcomeSet> a = to_set(request.a(), "a");
  if (!a.ok()) return a.status();
  absl::StatusOr<preferences::OutcomeSet> b = to_set(request.b(), "b");
  if (!b.ok()) return b.status();
  v1::CompareOutcomesResponse out;
  switch (order.Compare(*a, *b)) {
    case preferences::Verdict::kBetter:
      out.set_verdict(v1::VERDICT_BETTER);
      break;
    case preferences::Verdict::kWorse:
      out.set_verdict(v1::VERDICT_WORSE);
      break;
    case preferences::Verdict::kIndifferent:
      out.set_verdict(v1::VERDICT_INDIFFERENT);
      break;
    case preferences::Verdict::kIncomparable:
      out.set_verdict(v1::VERDICT_INCOMPARABLE);
      break;
  }
  for (int i = 0; i < order.size(); ++i) {
    if (((order.MostPreferred(*a) >> i) & 1) != 0)
      out.add_most_preferred_a(order.outcome(i).Label());
    if (((order.MostPreferred(*b) >> i) & 1) != 0)
      out.add_most_preferred_b(order.outcome(i).Label());
  }
  return out;
}

v1::ServerStatus SessionManager::Status() {
  v1::ServerStatus out;
  out.set_sessions(num_sessions());
  out.set_robots(robots_total_);
  auto fill = [](const CacheCounts& c, v1::CacheStats* s) {
    s->set_entries(c.entries);
    s->set_hits(c.hits);
    s->set_misses(c.misses);
    s->set_evictions(c.evictions);
    s->set_bytes(c.bytes);
    s->set_capacity_bytes(c.capacity_bytes);
  };
  fill(automata_.Counts(), out.mutable_automaton_cache());
  fill(plans_.Counts(), out.mutable_plan_cache());
  out.set_blobs(store_->CountBlobs().value_or(0));
  return out;
}

}  // namespace opportune::server
