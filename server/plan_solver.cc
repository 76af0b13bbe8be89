#include "server/plan_solver.h"

#include <algorithm>
#include <new>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/service_errors.h"

namespace opportune::server {

using planning::Plan;

bool ComputesImprovementProbabilities(const v1::SessionOptions& options) {
  return options.improvement_probabilities() ||
         options.mode() == v1::MODE_MAX_PROBABILITY;
}

double ProbabilityEpsilon(const v1::SessionOptions& options) {
  return options.probability_epsilon() != 0 ? options.probability_epsilon() : 1e-6;
}

absl::StatusOr<SolvedPlan> PlanSolver::Solve(const v1::CreateSessionRequest& request,
                                             const ProgressFn& progress,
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
    return ProductTooLarge(absl::ResourceExhaustedError(
        absl::StrCat("max_product_states ", options.max_product_states(),
                     " is above this server's limit of ", limits_.max_product_states)));
  }
  if (options.plan_from_initial_states() && options.starts_size() > 0) {
    return BadField(absl::InvalidArgumentError(
                        "give either starts or plan_from_initial_states, not both"),
                    "options.starts", "BAD_OPTIONS");
  }
  if (options.mode() < 0 || options.mode() > v1::MODE_MAX_PROBABILITY) {
    return UnknownMode(options.mode(), "options.mode");
  }
  // Also refuses NaN.
  if (const double e = options.probability_epsilon();
      !(e == 0 || (e >= 1e-10 && e <= 0.1))) {
    return BadField(absl::InvalidArgumentError(absl::StrCat(
                        "probability_epsilon ", e, " is outside [1e-10, 0.1] (0: 1e-6)")),
                    "options.probability_epsilon", "BAD_OPTIONS");
  }
  report("loading model", 0.0, "");
  absl::StatusOr<ResolvedModel> resolved =
      ResolveModel(request.model(), blobs_, limits_.max_model_bytes);
  if (!resolved.ok()) return resolved.status();
  if (absl::Status s = stop(); !s.ok()) return s;
  report("compiling specification", 0.05, "");
  absl::StatusOr<SpecificationCompiler::Compiled> compiled =
      compiler_.Compile(request.specification(), "specification", stop);
  if (!compiled.ok()) return compiled.status();

  SolvedPlan out;
  out.automaton_cache_hit = compiled->cache_hit;
  out.model_sha256 = resolved->sha256;
  const std::string key = absl::StrCat(
      resolved->sha256, "|", SpecificationKey(compiled->automaton->order()), "|",
      options.plan_from_initial_states() ? "initial" : "listed", ":",
      absl::StrJoin(options.starts(), ";"), "|rank:", options.max_rank(),
      "|p:", ComputesImprovementProbabilities(options) ? "best" : "",
      options.node_probabilities() ? "+nodes" : "", ":", ProbabilityEpsilon(options));
  out.plan = plans_.Find(key);
  const uint64_t max_states = options.max_product_states() != 0
                                  ? options.max_product_states()
                                  : limits_.max_product_states;
  // A cached or shared solution obeys the same limit as a fresh one would.
  auto within_limit = [&](const Plan& plan) -> absl::Status {
    if (plan.product().num_states() <= max_states) return absl::OkStatus();
    return ProductTooLarge(absl::ResourceExhaustedError(
        absl::StrCat("the product has ", plan.product().num_states(),
                     " states, more than max_product_states = ", max_states)));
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
        absl::StatusOr<std::shared_ptr<const Plan>> solved;
        try {
          solved = SolveUncached(*std::move(resolved), *compiled, options, max_states,
                                 report, stop);
        } catch (const std::bad_alloc&) {
          // What the budget does not count ran out: refused, and everything the solve
          // held is freed on the way out.
          solved = rpc::WithReason(absl::ResourceExhaustedError(
                                       "the server ran out of memory while solving this "
                                       "session; retry later or ask for less"),
                                   "OUT_OF_MEMORY");
        }
        // Cached before the flight ends: a request arriving between the two would find
        // neither and solve again.
        if (solved.ok())
          plans_.Insert(key, *solved, planning::HeldBytes((*solved)->shape()));
        return solved;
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
  if (metrics_ != nullptr) metrics_->ObserveSolve(out.seconds, false);
  return out;
}

absl::StatusOr<std::shared_ptr<const Plan>> PlanSolver::SolveUncached(
    ResolvedModel resolved, const SpecificationCompiler::Compiled& compiled,
    const v1::SessionOptions& options, uint64_t max_states, const ReportFn& report,
    const StopFn& stop) {
  // The parsed model is charged with the solve, once its size is known (below); one
  // larger than the whole budget could never be.
  absl::StatusOr<mdp::Mdp> parsed = ParseModel(
      resolved, stop, std::min(limits_.max_model_memory_bytes, memory_.total()));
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
  // The product grows before its solve can be admitted (its size is known only once
  // built): it may grow only as far as the budget's free memory, less the model's
  // share, can hold it while it is built (its arrays: 24 bytes a state, 8 a choice, 4
  // a transition at the model's mean out-degrees; and the sweep's set of pairs, 16 a
  // state), so that a product too large for the budget is refused while it grows, not
  // once it has taken the memory.
  const double per_state = 1.0 / double(std::max<uint64_t>(1, model->num_states()));
  const uint64_t bytes_per_product_state =
      24 + 16 +
      uint64_t(8 * double(model->num_choices()) * per_state +
               4 * double(model->num_transitions()) * per_state + 1);
  planning::SolutionShape model_only;
  model_only.model_states = model->num_states();
  model_only.model_transitions = model->num_transitions();
  const uint64_t model_bytes = planning::HeldBytes(model_only);
  const auto free_for_product = [&] {
    const uint64_t free = memory_.available();
    return free > model_bytes ? free - model_bytes : 0;
  };
  uint64_t available = free_for_product();
  uint64_t affordable_states = available / bytes_per_product_state;
  solve.max_product_states = std::min<uint64_t>(max_states, affordable_states);
  solve.max_rank = options.max_rank() != 0 ? options.max_rank() : 8;
  solve.threads = limits_.solver_threads;
  solve.improvement_probabilities = ComputesImprovementProbabilities(options);
  solve.node_probabilities = options.node_probabilities();
  solve.probability_epsilon = ProbabilityEpsilon(options);
  solve.max_solve_bytes = limits_.max_solve_memory_bytes;
  // The solve's peak is reserved from the process's budget before anything per node
  // is allocated; cached plans no session holds make room if needed. What the plan
  // keeps stays reserved for as long as the plan lives.
  MemoryLease lease;
  uint64_t held = 0;
  solve.admit_memory = [&](const planning::SolutionShape& shape) -> absl::Status {
    const uint64_t peak = planning::PeakSolveBytes(shape);
    absl::StatusOr<MemoryLease> l = memory_.Reserve(peak, "this solve");
    if (!l.ok() && plans_.EvictUnshared(peak) > 0) {
      l = memory_.Reserve(peak, "this solve");
    }
    if (!l.ok()) return l.status();
    lease = *std::move(l);
    held = planning::HeldBytes(shape);
    return absl::OkStatus();
  };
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
  const auto stopped_by_budget = [&] {
    return !plan.ok() && plan.status().code() == absl::StatusCode::kResourceExhausted &&
           !plan.status().GetPayload(planning::kSolveMemoryPayload) &&
           rpc::ReasonOf(plan.status()).empty() && affordable_states < max_states;
  };
  if (stopped.ok() && stopped_by_budget() &&
      plans_.EvictUnshared((affordable_states + 1) * bytes_per_product_state) > 0) {
    // Cached plans no session holds made room: once more, with what is free now.
    available = free_for_product();
    affordable_states = available / bytes_per_product_state;
    solve.max_product_states = std::min<uint64_t>(max_states, affordable_states);
    plan = Plan::Solve(model, compiled.automaton, solve);
  }
  if (!stopped.ok()) return stopped;
  if (stopped_by_budget()) {
    return rpc::WithReason(
        absl::ResourceExhaustedError(absl::StrCat(
            "the product grew past ", affordable_states,
            " states, as many as this server's free memory budget can hold besides "
            "the model (",
            available >> 20, " MiB of ", memory_.total() >> 20,
            " MiB, --max-memory-mb) at about ", bytes_per_product_state,
            " bytes a state; delete sessions or ask for less")),
        "MEMORY_BUDGET",
        {{"needed_bytes",
          absl::StrCat((affordable_states + 1) * bytes_per_product_state)},
         {"available_bytes", absl::StrCat(available)},
         {"budget_bytes", absl::StrCat(memory_.total())}});
  }
  if (!plan.ok() && rpc::ReasonOf(plan.status()) == "MEMORY_BUDGET") {
    return plan.status();
  }
  if (plan.ok()) {
    lease.ShrinkTo(held);
    // The plan carries its lease: the last session or cache entry to drop it gives
    // its memory back to the budget.
    struct Held {
      std::shared_ptr<const Plan> plan;
      MemoryLease lease;
    };
    auto holder = std::make_shared<Held>(Held{*std::move(plan), std::move(lease)});
    return std::shared_ptr<const Plan>(holder, holder->plan.get());
  }
  if (!plan.ok() && plan.status().code() == absl::StatusCode::kOutOfRange) {
    // The sound solver cannot certify this epsilon in double precision on this model
    // (chains of slowly converging components): the request's precision, not the
    // server, is at fault.
    return BadField(absl::InvalidArgumentError(plan.status().message()),
                    "options.probability_epsilon", "EPSILON_NOT_CERTIFIABLE");
  }
  if (!plan.ok() && plan.status().GetPayload(planning::kSolveMemoryPayload)) {
    return SolveTooLarge(plan.status());
  }
  if (!plan.ok() && plan.status().code() == absl::StatusCode::kResourceExhausted) {
    return ProductTooLarge(plan.status());
  }
  return plan;
}

}  // namespace opportune::server
