#include "tests/server/fault_fleet.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <sstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "gtest/gtest.h"
#include "proto/robot_update.h"
#include "proto/status_details.h"
#include "server/decision_proto.h"

namespace opportune::testing {
namespace {

// The pause before resending after an error: the store or the server may be down for
// a second or more; this keeps a client's retries (and a restarted server's first
// connection attempts) few.
constexpr std::chrono::milliseconds kRetryPause{200};
// Sequence refusals a robot resumes from at most (then it stops).
constexpr size_t kMaxResumes = 8;

// A robot that cannot change its state any more: every choice of `s` loops back to it
// (the running example's robots with an empty battery: `idle` only).
bool Stuck(const mdp::Mdp& m, mdp::StateIndex s) {
  for (mdp::ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
    for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
      if (m.successor(t) != s) return false;
    }
  }
  return true;
}

// Differences between a decision the server answered and the oracle's, "" if none.
std::string DecisionDiff(const v1::Decision& got, const v1::Decision& want) {
  std::vector<std::string> out;
  if (got.state() != want.state())
    out.push_back(absl::StrCat("state ", got.state(), " (oracle ", want.state(), ")"));
  if (got.automaton_state() != want.automaton_state())
    out.push_back(absl::StrCat("automaton state ", got.automaton_state(), " (oracle ",
                               want.automaton_state(), ")"));
  if (got.rule() != want.rule())
    out.push_back(absl::StrCat("rule ", v1::Rule_Name(got.rule()), " (oracle ",
                               v1::Rule_Name(want.rule()), ")"));
  if (got.action() != want.action())
    out.push_back(absl::StrCat("action ", got.action(), " (oracle ", want.action(), ")"));
  if (got.aim() != want.aim())
    out.push_back(absl::StrCat("aim '", got.aim(), "' (oracle '", want.aim(), "')"));
  return absl::StrJoin(out, ", ");
}

std::string Short(const v1::Decision& d) {
  return absl::StrCat(d.state(), " q", d.automaton_state(), " ", v1::Rule_Name(d.rule()),
                      " ", d.action(), d.aim().empty() ? "" : " aim ", d.aim());
}

std::string Payload(const v1::RobotUpdate& u) {
  return absl::StrCat("seq ", u.seq(), " (", u.state(), u.resync() ? ", resync" : "",
                      u.action().empty() ? "" : ", after ", u.action(), ")");
}

// A transient failure: the client sends the same update again. Anything else
// (FAILED_PRECONDITION: a sequence refusal, NOT_FOUND, INVALID_ARGUMENT, ...) cannot
// become OK by resending it.
bool Retryable(const absl::Status& s) {
  switch (s.code()) {
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kCancelled:
    case absl::StatusCode::kInternal:
    case absl::StatusCode::kUnknown:
      return true;
    default:
      return false;
  }
}

}  // namespace

std::string DescribeStatus(const absl::Status& status) {
  if (status.ok()) return "OK";
  std::string out = absl::StatusCodeToString(status.code());
  const std::string reason = rpc::ReasonOf(status);
  if (!reason.empty()) absl::StrAppend(&out, " ", reason);
  for (const char* key : {"expected_seq", "current_seq"}) {
    const std::string value = rpc::MetadataOf(status, key);
    if (!value.empty()) absl::StrAppend(&out, " ", key, "=", value);
  }
  absl::StrAppend(&out, ": ", status.message());
  return out;
}

const char* PathName(UpdatePath path) {
  switch (path) {
    case UpdatePath::kBatches:
      return "StreamActionBatches";
    case UpdatePath::kUnary:
      return "GetAction";
    case UpdatePath::kStream:
      return "StreamActions";
  }
  return "?";
}

std::vector<FaultRobot> PlanFaultRobots(const std::shared_ptr<const planning::Plan>& plan,
                                        planning::Mode mode, const std::string& session,
                                        int robots, uint64_t steps, uint64_t seed) {
  const mdp::Mdp& m = plan->model();
  std::vector<FaultRobot> out;
  for (int r = 0; r < robots; ++r) {
    std::mt19937_64 rng(seed * 1000 + uint64_t(r));
    FaultRobot robot;
    robot.id = absl::StrCat("robot-", r);
    planning::Executor local(plan, mode);
    // A start the robot can move from, planned from (the session plans from every
    // state; the initial state if the draw finds none).
    mdp::StateIndex start = m.initial_states().front();
    for (int attempt = 0; attempt < 100; ++attempt) {
      const mdp::StateIndex s = mdp::StateIndex(rng() % m.num_states());
      planning::Executor trial(plan, mode);
      if (!Stuck(m, s) && trial.Start(s).ok()) {
        start = s;
        break;
      }
    }
    robot.start = m.StateName(start);
    planning::Decision d = local.Start(start).value();
    for (uint64_t seq = 1; seq <= steps; ++seq) {
      v1::RobotUpdate u;
      u.set_session_id(session);
      u.set_robot_id(robot.id);
      u.set_seq(seq);
      const mdp::StateIndex at = d.model_state;
      if (Stuck(m, at)) {
        // Carried (recharged) to a state it can move from: resync, as the server
        // does it (the automaton steps on the new state's label).
        for (int attempt = 0; attempt < 1000; ++attempt) {
          const mdp::StateIndex to = mdp::StateIndex(rng() % m.num_states());
          if (Stuck(m, to)) continue;
          planning::Executor trial = local;
          absl::StatusOr<planning::Decision> next =
              trial.Resync(to, plan->Step(d.automaton_state, to));
          if (!next.ok()) continue;
          local = std::move(trial);
          d = *std::move(next);
          u.set_state(m.StateName(to));
          u.set_resync(true);
          break;
        }
      }
      if (!u.resync()) {
        // The recommended action (else any of the state's), and a successor the model
        // gives positive probability.
        mdp::ChoiceIndex c = m.choice_begin(at);
        for (mdp::ChoiceIndex k = m.choice_begin(at); k < m.choice_end(at); ++k) {
          if (m.action(k) == d.action) c = k;
        }
        std::vector<mdp::StateIndex> possible;
        for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
          if (m.probability(t) > 0) possible.push_back(m.successor(t));
        }
        const mdp::StateIndex next = possible[rng() % possible.size()];
        d = local.Observe(next, m.action(c)).value();
        u.set_state(m.StateName(next));
        u.set_action(m.action(c));
      }
      robot.updates.push_back(u);
      robot.expected.push_back(server::DecisionToProto(*plan, d));
    }
    out.push_back(std::move(robot));
  }
  return out;
}

absl::Status CreateFaultRobots(client::Client& client, const std::string& session,
                               const std::vector<FaultRobot>& robots) {
  for (const FaultRobot& robot : robots) {
    v1::CreateRobotRequest create;
    create.set_session_id(session);
    create.set_robot_id(robot.id);
    create.set_state(robot.start);
    if (absl::StatusOr<v1::Robot> r = client.CreateRobot(create); !r.ok()) {
      return r.status();
    }
  }
  return absl::OkStatus();
}

FaultFleet::FaultFleet(client::ClientOptions options, std::string session,
                       std::vector<FaultRobot> robots, std::vector<UpdatePath> paths,
                       std::chrono::milliseconds pace, std::chrono::milliseconds budget)
    : options_(std::move(options)),
      session_(std::move(session)),
      robots_(std::move(robots)),
      paths_(std::move(paths)),
      pace_(pace),
      budget_(budget),
      epoch_(std::chrono::steady_clock::now()),
      logs_(robots_.size()) {
  for (UpdatePath p : {UpdatePath::kBatches, UpdatePath::kUnary, UpdatePath::kStream}) {
    acked_[p] = 0;
    active_[p] = 0;
  }
  for (size_t i = 0; i < robots_.size(); ++i) logs_[i].path = paths_[i];
}

FaultFleet::~FaultFleet() {
  abandoned_ = true;
  Stop();
}

int64_t FaultFleet::NowMs() const {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::steady_clock::now() - epoch_)
      .count();
}

void FaultFleet::Start() {
  for (UpdatePath p : {UpdatePath::kBatches, UpdatePath::kUnary, UpdatePath::kStream}) {
    std::vector<size_t> mine;
    for (size_t i = 0; i < robots_.size(); ++i)
      if (paths_[i] == p) mine.push_back(i);
    if (mine.empty()) continue;
    active_[p] = int(mine.size());
    threads_.emplace_back([this, p, mine] { Drive(p, mine); });
  }
}

void FaultFleet::Note(const std::string& event) {
  absl::MutexLock lock(&mu_);
  events_.emplace_back(NowMs(), event);
}

bool FaultFleet::WaitForProgress(int more, std::chrono::milliseconds timeout) {
  std::map<UpdatePath, int> from;
  for (auto& [p, n] : acked_) from[p] = n.load();
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    bool all = true;
    for (auto& [p, n] : acked_) {
      all = all && (n.load() >= from[p] + more || active_[p].load() == 0);
    }
    if (all) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

void FaultFleet::Stop() {
  stopping_ = true;
  for (std::thread& t : threads_) t.join();
  threads_.clear();
}

bool FaultFleet::Active(const Driven& d) const {
  // The last update of a trajectory is kept for the check afterwards.
  return !d.done && !abandoned_.load() && d.next < robots_[d.robot].updates.size() &&
         (d.in_doubt || !stopping_.load());
}

void FaultFleet::CountError(UpdatePath path, const absl::Status& status) {
  std::string key = absl::StatusCodeToString(status.code());
  const std::string reason = rpc::ReasonOf(status);
  if (!reason.empty()) absl::StrAppend(&key, " ", reason);
  if (std::getenv("OPPORTUNE_FAULT_TRACE") != nullptr) {  // every error, as it comes
    std::fprintf(stderr, "%.3f s %s: %s\n", double(NowMs()) / 1000, PathName(path),
                 DescribeStatus(status).c_str());
  }
  absl::MutexLock lock(&mu_);
  ++errors_[path][key];
}

void FaultFleet::Answered(Driven& d, const absl::StatusOr<v1::ActionResponse>& answer,
                          bool& had_error) {
  const FaultRobot& robot = robots_[d.robot];
  const UpdatePath path = paths_[d.robot];
  if (answer.ok()) {
    absl::MutexLock lock(&mu_);
    RobotLog& log = logs_[d.robot];
    log.acks.push_back(
        {d.next, answer->decision(), answer->replayed(), NowMs(), d.sends});
    if (answer->seq() != d.next || answer->robot_id() != robot.id) {
      log.anomalies.push_back(absl::StrCat("update ", d.next, " was answered for robot ",
                                           answer->robot_id(), " seq ", answer->seq()));
    }
    if (const std::string diff =
            DecisionDiff(answer->decision(), robot.expected[d.next - 1]);
        !diff.empty()) {
      log.anomalies.push_back(absl::StrCat(
          "update ", d.next, " was acknowledged (replayed=", answer->replayed(), ") ",
          When(log.acks.back().at_ms),
          " with another decision than the local executor's: ", diff));
    }
    ++d.next;
    d.in_doubt = false;
    d.sends = 0;
    ++acked_[path];
    return;
  }
  had_error = true;
  CountError(path, answer.status());
  if (Retryable(answer.status())) return;
  absl::MutexLock lock(&mu_);
  RobotLog& log = logs_[d.robot];
  Refusal refusal{d.next, answer.status(), NowMs(), "", 0};
  const std::string reason = rpc::ReasonOf(answer.status());
  uint64_t expected = 0;
  if ((reason == "SKIPPED_SEQUENCE" || reason == "STALE_SEQUENCE") &&
      absl::SimpleAtoi(rpc::MetadataOf(answer.status(), "expected_seq"), &expected) &&
      expected >= 1 && expected < robots_[d.robot].updates.size() &&
      log.refusals.size() < kMaxResumes) {
    std::vector<std::string> lost;
    for (size_t i = log.resumed_acks; i < log.acks.size(); ++i) {
      const Acknowledgement& a = log.acks[i];
      if (a.seq >= expected) {
        lost.push_back(absl::StrCat("seq ", a.seq, a.replayed ? " replayed=true " : " ",
                                    When(a.at_ms)));
      }
    }
    refusal.lost = absl::StrJoin(lost, "; ");
    refusal.resumed_at = expected;
    log.refusals.push_back(std::move(refusal));
    log.resumed_acks = log.acks.size();
    d.next = expected;  // what the server holds is where the robot goes on
    d.in_doubt = false;
    d.sends = 0;
    return;
  }
  log.refusals.push_back(std::move(refusal));
  d.done = true;
  d.in_doubt = false;
}

void FaultFleet::Drive(UpdatePath path, std::vector<size_t> robots) {
  std::vector<Driven> driven;
  for (size_t r : robots) driven.push_back(Driven{r});
  absl::StatusOr<std::unique_ptr<client::Client>> connected =
      client::Client::Connect(options_);
  if (!connected.ok()) {
    absl::MutexLock lock(&mu_);
    for (size_t r : robots) {
      logs_[r].anomalies.push_back("connect: " + connected.status().ToString());
    }
    active_[path] = 0;
    return;
  }
  std::unique_ptr<client::Client> owned = *std::move(connected);
  client::Client* current = owned.get();
  std::unique_ptr<client::ActionBatchStream> batches;
  std::unique_ptr<client::ActionStream> stream;
  // A stream that broke (the server died, the stream's deadline): its status is an
  // error like any other, and the updates it carried are sent again on a new one.
  auto broken = [&](auto& s, bool& had_error) {
    absl::Status status = s->Finish();
    if (status.ok()) status = absl::UnavailableError("the stream ended");
    s.reset();
    CountError(path, status);
    had_error = true;
  };
  const auto deadline = epoch_ + budget_;
  while (true) {
    const int active = int(std::count_if(driven.begin(), driven.end(),
                                         [&](const Driven& d) { return Active(d); }));
    active_[path] = active;
    if (active == 0) break;
    if (std::chrono::steady_clock::now() > deadline) {
      absl::MutexLock lock(&mu_);
      for (Driven& d : driven) {
        if (!Active(d)) continue;
        RobotLog& log = logs_[d.robot];
        if (d.in_doubt) log.unresolved_seq = d.next;
        log.anomalies.push_back(absl::StrCat(
            "the client gave up at update ", d.next, " (", d.in_doubt ? "sent, " : "",
            "not acknowledged) when the fleet's budget of ", budget_.count(),
            " ms ran out"));
      }
      break;
    }
    bool had_error = false;
    client::Client& client = *current;
    if (path == UpdatePath::kBatches) {
      std::vector<Driven*> sent;
      v1::RobotUpdateBatch batch;
      for (Driven& d : driven) {
        if (!Active(d)) continue;
        *batch.add_updates() = robots_[d.robot].updates[d.next - 1];
        d.in_doubt = true;
        ++d.sends;
        sent.push_back(&d);
      }
      if (batches == nullptr) batches = client.OpenActionBatchStream(session_);
      v1::ActionBatch answer;
      if (!batches->Send(batch) || !batches->Read(answer)) {
        broken(batches, had_error);
      } else if (answer.has_error()) {
        const absl::Status refused = rpc::FromRpcStatus(answer.error());
        for (Driven* d : sent) Answered(*d, refused, had_error);
      } else if (size_t(answer.results_size()) != sent.size()) {
        {
          absl::MutexLock lock(&mu_);
          for (Driven* d : sent) {
            logs_[d->robot].anomalies.push_back(
                absl::StrCat("a batch of ", sent.size(), " updates was answered with ",
                             answer.results_size(), " results"));
          }
        }
        had_error = true;
      } else {
        for (size_t i = 0; i < sent.size(); ++i) {
          const v1::StreamActionsResponse& r = answer.results(int(i));
          if (r.robot_id() != robots_[sent[i]->robot].id || r.seq() != sent[i]->next) {
            absl::MutexLock lock(&mu_);
            logs_[sent[i]->robot].anomalies.push_back(
                absl::StrCat("update ", sent[i]->next, "'s result in a batch is for ",
                             r.robot_id(), " seq ", r.seq()));
          }
          Answered(*sent[i],
                   r.has_action() ? absl::StatusOr<v1::ActionResponse>(r.action())
                                  : rpc::FromRpcStatus(r.error()),
                   had_error);
        }
      }
    } else if (path == UpdatePath::kUnary) {
      for (Driven& d : driven) {
        if (!Active(d)) continue;
        d.in_doubt = true;
        ++d.sends;
        Answered(
            d,
            client.GetAction(rpc::ActionRequestOf(robots_[d.robot].updates[d.next - 1])),
            had_error);
      }
    } else {
      for (Driven& d : driven) {
        if (!Active(d)) continue;
        d.in_doubt = true;
        ++d.sends;
        if (stream == nullptr) stream = client.OpenActionStream(session_);
        v1::StreamActionsResponse r;
        if (!stream->Send(robots_[d.robot].updates[d.next - 1]) || !stream->Read(r)) {
          broken(stream, had_error);
          break;
        }
        if (r.robot_id() != robots_[d.robot].id || r.seq() != d.next) {
          absl::MutexLock lock(&mu_);
          logs_[d.robot].anomalies.push_back(
              absl::StrCat("update ", d.next, " was answered on the stream for ",
                           r.robot_id(), " seq ", r.seq()));
        }
        Answered(d,
                 r.has_action() ? absl::StatusOr<v1::ActionResponse>(r.action())
                                : rpc::FromRpcStatus(r.error()),
                 had_error);
      }
    }
    // A channel that failed to connect (the server was restarting) waits out gRPC's
    // reconnect backoff (a second and growing) before it tries again; a client that
    // knows the server is back at once replaces it.
    if (had_error &&
        current->channel()->GetState(false) == GRPC_CHANNEL_TRANSIENT_FAILURE) {
      absl::StatusOr<std::unique_ptr<client::Client>> again =
          client::Client::Connect(options_);
      if (again.ok()) {
        batches.reset();
        stream.reset();
        owned = *std::move(again);
        current = owned.get();
      }
    }
    std::this_thread::sleep_for(had_error ? kRetryPause : pace_);
  }
  if (batches != nullptr) batches->Finish().IgnoreError();
  if (stream != nullptr) stream->Finish().IgnoreError();
  active_[path] = 0;
}

std::string FaultFleet::When(int64_t at_ms) const {
  std::string out = absl::StrFormat("at %.2f s", double(at_ms) / 1000);
  const std::pair<int64_t, std::string>* before = nullptr;
  for (const auto& e : events_) {
    if (e.first <= at_ms) before = &e;
  }
  if (before != nullptr) {
    absl::StrAppend(
        &out, absl::StrFormat(" (%.2f s after %s)", double(at_ms - before->first) / 1000,
                              before->second));
  }
  return out;
}

std::string FaultFleet::Summary() const {
  absl::MutexLock lock(&mu_);
  std::ostringstream out;
  for (UpdatePath p : {UpdatePath::kBatches, UpdatePath::kUnary, UpdatePath::kStream}) {
    int robots = 0, acks = 0, replays = 0, first_sends = 0, refused = 0;
    for (size_t i = 0; i < logs_.size(); ++i) {
      if (paths_[i] != p) continue;
      ++robots;
      acks += int(logs_[i].acks.size());
      for (const Acknowledgement& a : logs_[i].acks) {
        replays += a.replayed ? 1 : 0;
        first_sends += a.replayed && a.sends == 1 ? 1 : 0;
      }
      refused += logs_[i].refusals.empty() ? 0 : 1;
    }
    if (robots == 0) continue;
    out << "  " << PathName(p) << ": " << robots << " robots, " << acks
        << " acknowledged updates (" << replays << " replayed, " << first_sends
        << " of them to the update's first send), " << refused
        << " robots refused an update; errors seen:";
    auto e = errors_.find(p);
    if (e == errors_.end() || e->second.empty()) out << " none";
    if (e != errors_.end()) {
      for (const auto& [what, n] : e->second) out << " " << what << " x" << n << ";";
    }
    out << "\n";
  }
  out << "  faults:";
  for (const auto& [at, what] : events_) {
    out << absl::StrFormat(" %s at %.2f s;", what, double(at) / 1000);
  }
  out << "\n";
  return out.str();
}

void FaultFleet::ExpectEveryAcknowledgedUpdateStored(client::Client& client) {
  Stop();
  absl::MutexLock lock(&mu_);
  // Transient errors are retried here too (the store's connections are replaced on
  // the first calls after an outage); nothing else is.
  auto retried = [](auto call) {
    auto r = call();
    for (int i = 0; i < 50 && !r.ok() &&
                    (r.status().code() == absl::StatusCode::kUnavailable ||
                     r.status().code() == absl::StatusCode::kDeadlineExceeded);
         ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      r = call();
    }
    return r;
  };
  for (size_t i = 0; i < robots_.size(); ++i) {
    const FaultRobot& robot = robots_[i];
    const RobotLog& log = logs_[i];
    const std::string who = absl::StrCat(robot.id, " [", PathName(log.path), "]");
    for (const std::string& a : log.anomalies) ADD_FAILURE() << who << ": " << a;
    const uint64_t last = log.acks.empty() ? 0 : log.acks.back().seq;
    // The acknowledgements after `seq` (to say which acknowledged updates are lost,
    // and which of them were replays of what the store never confirmed).
    auto acknowledged_after = [&](uint64_t seq) {
      std::vector<std::string> out;
      for (size_t k = log.resumed_acks; k < log.acks.size(); ++k) {
        const Acknowledgement& a = log.acks[k];
        if (a.seq <= seq) continue;
        out.push_back(absl::StrCat("seq ", a.seq, a.replayed ? " replayed=true " : " ",
                                   When(a.at_ms)));
      }
      return absl::StrJoin(out, "; ");
    };
    for (const Refusal& r : log.refusals) {
      if (r.resumed_at != 0) {
        ADD_FAILURE() << who << ": update " << r.seq << " was refused " << When(r.at_ms)
                      << ": " << DescribeStatus(r.status)
                      << ". Acknowledged before and not in the store: "
                      << (r.lost.empty() ? "none" : r.lost)
                      << ". (The client resumed at seq " << r.resumed_at << ".)";
      } else {
        ADD_FAILURE() << who << ": update " << r.seq << " was refused " << When(r.at_ms)
                      << ": " << DescribeStatus(r.status)
                      << "; the robot was driven no further.";
      }
    }
    absl::StatusOr<v1::Robot> now =
        retried([&] { return client.GetRobot(session_, robot.id); });
    if (!now.ok()) {
      ADD_FAILURE() << who
                    << ": GetRobot after the faults: " << DescribeStatus(now.status());
      continue;
    }
    if (now->seq() < last) {
      ADD_FAILURE() << who
                    << ": acknowledged updates are lost: the last acknowledged is seq "
                    << last << ", but GetRobot says seq " << now->seq() << " (decision "
                    << Short(now->decision()) << "). Acknowledged and not stored: "
                    << acknowledged_after(now->seq())
                    << ". A replayed=true answer for an update the store never had is an "
                       "acknowledgement the store did not confirm.";
    } else if (now->seq() > last) {
      ADD_FAILURE() << who << ": GetRobot says seq " << now->seq()
                    << ", beyond the last acknowledged seq " << last
                    << (log.unresolved_seq == now->seq()
                            ? " (the client gave up on that update without an answer)"
                            : ": the server applied an update it never acknowledged");
    }
    if (last > 0) {
      // The acknowledged update again: the stored answer, nothing applied.
      const v1::RobotUpdate& u = robot.updates[last - 1];
      absl::StatusOr<v1::ActionResponse> again =
          retried([&] { return client.GetAction(rpc::ActionRequestOf(u)); });
      const Acknowledgement& acked = log.acks.back();
      if (!again.ok()) {
        ADD_FAILURE() << who << ": retrying the acknowledged update " << Payload(u)
                      << " (acknowledged " << When(acked.at_ms)
                      << (acked.replayed ? ", replayed=true" : "")
                      << ") is refused: " << DescribeStatus(again.status());
      } else if (!again->replayed()) {
        ADD_FAILURE() << who << ": retrying the acknowledged update " << Payload(u)
                      << " (acknowledged " << When(acked.at_ms)
                      << (acked.replayed ? ", replayed=true" : "")
                      << ") applied it anew (replayed=false): the store did not have it";
      } else if (again->decision().SerializeAsString() !=
                 acked.decision.SerializeAsString()) {
        ADD_FAILURE() << who << ": retrying the acknowledged update " << Payload(u)
                      << " replays decision " << Short(again->decision())
                      << ", not the acknowledged " << Short(acked.decision);
      }
    }
    if (last < robot.updates.size()) {
      const v1::RobotUpdate& u = robot.updates[last];
      absl::StatusOr<v1::ActionResponse> next =
          retried([&] { return client.GetAction(rpc::ActionRequestOf(u)); });
      if (!next.ok()) {
        ADD_FAILURE() << who << ": the update after the last acknowledged one, "
                      << Payload(u) << ", is refused: " << DescribeStatus(next.status());
      } else if (next->replayed()) {
        ADD_FAILURE() << who << ": the update after the last acknowledged one, "
                      << Payload(u) << ", was answered as a replay: the server had it "
                      << "before the client sent it";
      } else if (const std::string diff =
                     DecisionDiff(next->decision(), robot.expected[last]);
                 !diff.empty()) {
        ADD_FAILURE() << who << ": the update after the last acknowledged one, "
                      << Payload(u)
                      << ", decided otherwise than the local executor: " << diff;
      }
    }
  }
}

absl::StatusOr<FaultSetup> SetUpFaultFleet(const client::ClientOptions& server,
                                           uint64_t steps, uint64_t seed) {
  FaultSetup out;
  out.options = server;
  out.options.deadline = std::chrono::milliseconds(10000);
  out.options.session_deadline = std::chrono::milliseconds(20000);  // a stream's life
  absl::StatusOr<std::unique_ptr<client::Client>> client =
      client::Client::Connect(out.options);
  if (!client.ok()) return client.status();
  v1::CreateSessionRequest request = RunningExampleRequest("po2.pref");
  request.mutable_options()->set_mode(v1::MODE_ALLOW_POSITIVE);
  absl::StatusOr<v1::Session> session = (*client)->CreateSession(request);
  if (!session.ok()) return session.status();
  out.session = session->id();
  out.robots =
      PlanFaultRobots(RunningExamplePlan("po2.pref"), planning::Mode::kAllowPositive,
                      out.session, 8, steps, seed);
  if (absl::Status s = CreateFaultRobots(**client, out.session, out.robots); !s.ok()) {
    return s;
  }
  out.paths.assign(4, UpdatePath::kBatches);
  out.paths.insert(out.paths.end(), 2, UpdatePath::kUnary);
  out.paths.insert(out.paths.end(), 2, UpdatePath::kStream);
  return out;
}

}  // namespace opportune::testing
