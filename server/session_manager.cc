#include "server/session_manager.h"

#include <algorithm>
#include <random>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/automata/dfa_export.h"
#include "core/preferences/preference_export.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "server/decision_proto.h"
#include "server/list_pages.h"
#include "server/service_errors.h"
#include "server/session_views.h"

namespace opportune::server {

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

}  // namespace

SessionManager::SessionManager(std::unique_ptr<SessionStore> store, ServerLimits limits,
                               Metrics* metrics)
    : store_(std::move(store)),
      limits_(limits),
      memory_(limits.memory_budget_bytes != 0 ? limits.memory_budget_bytes
                                              : DefaultMemoryBudgetBytes()),
      compiler_(limits.automaton_cache_bytes),
      solver_(*store_, compiler_, limits, memory_, metrics),
      registry_(*store_),
      robots_(*store_, registry_, [this](SessionState& session, const StopFn& stop) {
        return EnsurePlan(session, stop);
      }) {}

absl::StatusOr<std::unique_ptr<SessionManager>> SessionManager::Create(
    std::unique_ptr<SessionStore> store, ServerLimits limits, Metrics* metrics) {
  std::unique_ptr<SessionManager> m(
      new SessionManager(std::move(store), limits, metrics));
  if (absl::Status s = m->registry_.LoadAll(); !s.ok()) return s;
  return m;
}

absl::StatusOr<bool> SessionManager::HasBlob(const std::string& sha256) {
  return store_->HasBlob(sha256);
}

absl::Status SessionManager::PutBlob(const std::string& sha256, const std::string& data) {
  return store_->PutBlob(sha256, data);
}

absl::StatusOr<v1::ValidateSpecificationResponse> SessionManager::ValidateSpecification(
    const v1::Specification& spec, const StopFn& stop) {
  return compiler_.Validate(spec, stop);
}

absl::StatusOr<v1::Session> SessionManager::CreateSession(
    const std::string& tenant, const v1::CreateSessionRequest& request,
    const ProgressFn& progress, const StopFn& stop) {
  // The place is taken before the solve, so that creations solving at once cannot
  // all pass the limit; it is given back if the creation fails.
  absl::StatusOr<SessionRegistry::Reservation> place =
      registry_.Reserve(limits_.max_sessions);
  if (!place.ok()) return place.status();
  absl::StatusOr<SolvedPlan> solved = solver_.Solve(request, progress, stop);
  if (!solved.ok()) return solved.status();

  auto session = std::make_shared<SessionState>();
  session->id = RandomId("s-");
  session->tenant = tenant;
  session->created_unix_ms = absl::ToUnixMillis(absl::Now());
  session->request = request;
  if (absl::Status s = MoveInlineToBlobs(*session->request.mutable_model(), *store_);
      !s.ok()) {
    return s;
  }

  const v1::Session summary =
      SummarizeSolved(*solved, ModeOf(*session, v1::MODE_UNSPECIFIED));
  {
    absl::MutexLock lock(&session->mu);
    session->plan = solved->plan;
    session->summary = summary;
  }
  StoredSession stored{session->id, tenant, session->created_unix_ms,
                       session->request.SerializeAsString()};
  if (absl::Status s = store_->PutSession(stored); !s.ok()) return s;
  registry_.Add(session);
  return Describe(*session);
}

uint64_t SessionManager::num_sessions() const { return registry_.num_sessions(); }

absl::StatusOr<std::shared_ptr<const Plan>> SessionManager::EnsurePlan(
    SessionState& session, const StopFn& stop) {
  {
    absl::MutexLock lock(&session.mu);
    if (session.plan != nullptr) return session.plan;
  }
  // Concurrent callers share one solve (PlanSolver's single flight), each waiting with
  // its own stop; the server's solve-time limit applies as it does to a creation.
  absl::StatusOr<SolvedPlan> solved = solver_.Solve(
      session.request, nullptr, LimitedStop(stop, limits_.max_solve_seconds));
  if (!solved.ok()) {
    return absl::Status(
        solved.status().code(),
        absl::StrCat("rebuilding session ", session.id, ": ", solved.status().message()));
  }
  const v1::Session summary =
      SummarizeSolved(*solved, ModeOf(session, v1::MODE_UNSPECIFIED));
  absl::MutexLock lock(&session.mu);
  if (session.plan == nullptr) {  // else solved by a concurrent caller first
    session.plan = solved->plan;
    session.summary = summary;
  }
  return session.plan;
}

absl::StatusOr<v1::Session> SessionManager::GetSession(const std::string& tenant,
                                                       const std::string& id) {
  absl::StatusOr<std::shared_ptr<SessionState>> s = registry_.Find(tenant, id);
  if (!s.ok()) return s.status();
  return Describe(**s);
}

absl::StatusOr<v1::ListSessionsResponse> SessionManager::ListSessions(
    const std::string& tenant, const v1::ListSessionsRequest& request) {
  absl::StatusOr<PageRequest> page = ReadPageRequest(
      request.page_size(), request.page_token(), Listing::kSessions, /*scope=*/"");
  if (!page.ok()) return page.status();
  absl::StatusOr<std::vector<std::shared_ptr<SessionState>>> mine =
      registry_.List(tenant);  // by id
  if (!mine.ok()) return mine.status();
  auto next = std::upper_bound(
      mine->begin(), mine->end(), page->after,
      [](const std::string& after, const auto& s) { return after < s->id; });
  v1::ListSessionsResponse out;
  PageBudget budget(limits_.max_message_bytes);
  for (; next != mine->end(); ++next) {
    if (static_cast<size_t>(out.sessions_size()) == page->max_items) break;
    v1::Session described = Describe(**next);
    const size_t bytes = described.ByteSizeLong();
    if (!budget.Take(bytes)) {
      if (out.sessions_size() == 0) {
        return ItemTooLarge("session", (*next)->id, bytes, limits_.max_message_bytes);
      }
      break;
    }
    *out.add_sessions() = std::move(described);
  }
  if (next != mine->end()) {
    out.set_next_page_token(
        PageToken(Listing::kSessions, "", out.sessions(out.sessions_size() - 1).id()));
  }
  return out;
}

absl::Status SessionManager::DeleteSession(const std::string& tenant,
                                           const std::string& id) {
  absl::StatusOr<std::shared_ptr<SessionState>> s = registry_.Find(tenant, id);
  if (!s.ok()) return s.status();
  if (absl::Status st = store_->DeleteSession(id); !st.ok()) return st;
  registry_.Forget(**s);
  return absl::OkStatus();
}

absl::StatusOr<v1::Robot> SessionManager::CreateRobot(
    const std::string& tenant, const v1::CreateRobotRequest& request,
    const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<SessionState>> found =
      registry_.Find(tenant, request.session_id());
  if (!found.ok()) return found.status();
  SessionState& session = **found;
  std::string robot_id = request.robot_id();
  if (robot_id.empty()) {
    // Named after the request_id when there is one, so that a retry finds its robot.
    robot_id =
        request.request_id().empty()
            ? RandomId("robot-")
            : absl::StrCat("robot-", Sha256Hex(absl::StrCat(request.session_id().size(),
                                                            ":", request.session_id(),
                                                            ":", request.request_id()))
                                         .substr(0, 16));
  }
  if (!request.request_id().empty() && !ValidRobotId(request.request_id())) {
    return BadField(absl::InvalidArgumentError(
                        "request ids are 1 to 128 letters, digits, '-', '_' or '.'"),
                    "request_id", "BAD_REQUEST_ID");
  }
  if (!ValidRobotId(robot_id)) {
    return BadField(absl::InvalidArgumentError(
                        "robot ids are 1 to 128 letters, digits, '-', '_' or '.'"),
                    "robot_id", "BAD_ROBOT_ID");
  }
  return robots_.Create(session, request, robot_id, limits_.max_robots_per_session, stop);
}

absl::StatusOr<v1::Robot> SessionManager::GetRobot(const std::string& tenant,
                                                   const std::string& session_id,
                                                   const std::string& robot_id,
                                                   const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<SessionState>> session =
      registry_.Find(tenant, session_id);
  if (!session.ok()) return session.status();
  return robots_.View(**session, robot_id, stop);
}

absl::StatusOr<v1::ListRobotsResponse> SessionManager::ListRobots(
    const std::string& tenant, const v1::ListRobotsRequest& request) {
  const std::string& session_id = request.session_id();
  absl::StatusOr<std::shared_ptr<SessionState>> session =
      registry_.Find(tenant, session_id);
  if (!session.ok()) return session.status();
  absl::StatusOr<PageRequest> page = ReadPageRequest(
      request.page_size(), request.page_token(), Listing::kRobots, session_id);
  if (!page.ok()) return page.status();
  std::vector<std::string> ids;
  if (store_->shared()) {  // robots added through other replicas too
    absl::StatusOr<std::vector<std::string>> stored = store_->LoadRobotIdsOf(session_id);
    if (!stored.ok()) return stored.status();
    ids = *std::move(stored);
  } else {
    absl::MutexLock lock(&(*session)->mu);
    ids.reserve((*session)->robots.size());
    for (const auto& [id, r] : (*session)->robots) ids.push_back(id);
  }
  bool more = false;
  const std::vector<std::string> chosen = PageOfIds(std::move(ids), *page, more);
  v1::ListRobotsResponse out;
  PageBudget budget(limits_.max_message_bytes);
  std::string last;  // the last id looked at: the next page starts after it
  for (const std::string& id : chosen) {
    absl::StatusOr<v1::Robot> r = robots_.View(**session, id);
    if (!r.ok()) {
      if (r.status().code() != absl::StatusCode::kNotFound) return r.status();
      last = id;  // deleted meanwhile
      continue;
    }
    const size_t bytes = r->ByteSizeLong();
    if (!budget.Take(bytes)) {
      if (out.robots_size() == 0) {
        return ItemTooLarge("robot", id, bytes, limits_.max_message_bytes);
      }
      more = true;
      break;
    }
    *out.add_robots() = *std::move(r);
    last = id;
  }
  if (more) out.set_next_page_token(PageToken(Listing::kRobots, session_id, last));
  return out;
}

absl::Status SessionManager::DeleteRobot(const std::string& tenant,
                                         const std::string& session_id,
                                         const std::string& robot_id) {
  absl::StatusOr<std::shared_ptr<SessionState>> session =
      registry_.Find(tenant, session_id);
  if (!session.ok()) return session.status();
  // Found as GetRobot and Act find it: a robot another replica created is in the store.
  absl::StatusOr<std::shared_ptr<RobotState>> robot =
      registry_.FindRobot(**session, robot_id);
  if (!robot.ok()) return robot.status();
  if (absl::Status s = store_->DeleteRobot(session_id, robot_id); !s.ok()) return s;
  registry_.DropRobot(**session, robot_id);
  return absl::OkStatus();
}

absl::StatusOr<v1::ActionResponse> SessionManager::Act(
    const std::string& tenant, const v1::GetActionRequest& request, const StopFn& stop) {
  absl::StatusOr<std::shared_ptr<SessionState>> found = registry_.Find(
      tenant, request.session_id(), /*confirm=*/request.robot_id().empty());
  if (!found.ok()) return found.status();
  SessionState& session = **found;
  if (request.robot_id().empty()) {  // stateless: a fresh start at the state
    absl::StatusOr<RobotUpdates::FreshStart> start =
        robots_.Start(session, request.state(), request.mode(),
                      request.with_node_probabilities(), stop);
    if (!start.ok()) return start.status();
    v1::ActionResponse out;
    out.set_session_id(session.id);
    *out.mutable_decision() =
        DecisionToProto(*start->plan, start->decision, request.with_node_probabilities());
    return out;
  }
  return robots_.Act(session, request, stop);
}

std::vector<absl::StatusOr<v1::ActionResponse>> SessionManager::ActBatch(
    const std::string& tenant, const std::vector<v1::GetActionRequest>& requests,
    const StopFn& stop) {
  std::vector<absl::StatusOr<v1::ActionResponse>> out(requests.size(),
                                                      absl::UnknownError("not decided"));
  std::vector<std::shared_ptr<SessionState>> sessions;  // alive while the batch runs
  std::vector<RobotUpdates::BatchItem> items;
  std::vector<size_t> index_of;
  for (size_t i = 0; i < requests.size(); ++i) {
    if (requests[i].robot_id().empty()) {  // stateless: nothing to store
      out[i] = Act(tenant, requests[i], stop);
      continue;
    }
    absl::StatusOr<std::shared_ptr<SessionState>> session =
        registry_.Find(tenant, requests[i].session_id(), /*confirm=*/false);
    if (!session.ok()) {
      out[i] = session.status();
      continue;
    }
    items.push_back({session->get(), &requests[i]});
    index_of.push_back(i);
    sessions.push_back(*std::move(session));
  }
  std::vector<absl::StatusOr<v1::ActionResponse>> decided = robots_.ActBatch(items, stop);
  for (size_t k = 0; k < items.size(); ++k) out[index_of[k]] = std::move(decided[k]);
  return out;
}

absl::StatusOr<std::shared_ptr<const PreferenceAutomaton>>
SessionManager::SessionAutomaton(const std::string& tenant,
                                 const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<SessionState>> session =
      registry_.Find(tenant, session_id);
  if (!session.ok()) return session.status();
  absl::StatusOr<SpecificationCompiler::Compiled> compiled =
      compiler_.Compile((*session)->request.specification(), "specification");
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
  out.set_robots(registry_.num_robots());
  auto fill = [](const CacheCounts& c, v1::CacheStats* s) {
    s->set_entries(c.entries);
    s->set_hits(c.hits);
    s->set_misses(c.misses);
    s->set_evictions(c.evictions);
    s->set_bytes(c.bytes);
    s->set_capacity_bytes(c.capacity_bytes);
  };
  fill(compiler_.Counts(), out.mutable_automaton_cache());
  fill(solver_.Counts(), out.mutable_plan_cache());
  out.set_blobs(store_->CountBlobs().value_or(0));
  out.set_memory_budget_bytes(memory_.total());
  out.set_memory_used_bytes(memory_.used());
  return out;
}

}  // namespace opportune::server
