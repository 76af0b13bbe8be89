#include "tools/opportune/reach_command.h"

#include <iostream>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/mdp/model_files.h"
#include "core/planning/qualitative.h"
#include "core/util/bitset.h"
#include "core/util/text_file.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {
namespace {

struct ReachArgs {
  mdp::ModelFiles files;
  std::string target;
  std::string avoid;
  bool positive = false;
  std::string states_file;
};

int RunReach(const ReachArgs& args) {
  namespace planning = planning;
  auto fail = [](const absl::Status& s) { return Fail("reach", s); };
  absl::Time t = absl::Now();
  auto phase = [&t](const char* name) {
    const absl::Time now = absl::Now();
    std::cout << "  " << name << ": " << absl::ToDoubleMilliseconds(now - t) << " ms\n";
    t = now;
  };
  std::cout << "phases:\n";
  absl::StatusOr<mdp::Mdp> m = mdp::LoadModelFiles(args.files);
  if (!m.ok()) return fail(m.status());
  phase("load");
  auto label_set = [&](const std::string& name) -> absl::StatusOr<Bitset> {
    const int p = m->proposition_index(name);
    if (p < 0) {
      return absl::InvalidArgumentError("the model has no label `" + name + "`");
    }
    Bitset set(m->num_states());
    for (mdp::StateIndex s = 0; s < m->num_states(); ++s) {
      if (((m->label(s) >> p) & 1) != 0) set.Set(s);
    }
    return set;
  };
  absl::StatusOr<Bitset> target = label_set(args.target);
  if (!target.ok()) return fail(target.status());
  absl::StatusOr<Bitset> avoid =
      args.avoid.empty() ? Bitset(m->num_states()) : label_set(args.avoid);
  if (!avoid.ok()) return fail(avoid.status());
  const planning::Predecessors pred(*m);
  phase("predecessors");
  const planning::ReachabilityQuery q{&*target, args.avoid.empty() ? nullptr : &*avoid,
                                      nullptr};
  const planning::ReachabilityResult r = args.positive
                                             ? planning::PositiveRegion(*m, pred, q)
                                             : planning::AlmostSureRegion(*m, pred, q);
  phase(args.positive ? "positive region" : "almost-sure region");
  size_t initial_in = 0;
  for (mdp::StateIndex s : m->initial_states()) initial_in += r.region.Test(s) ? 1 : 0;
  std::cout << "model: " << m->num_states() << " states, " << m->num_choices()
            << " choices, " << m->num_transitions() << " transitions\n"
            << (args.positive ? "Pmax > 0" : "Pmax = 1") << " for "
            << (args.avoid.empty() ? "" : "!" + args.avoid + " U ") << args.target << ": "
            << r.region.Count() << " states (" << initial_in << " of "
            << m->initial_states().size() << " initial)";
  if (!args.positive) std::cout << ", " << r.rounds << " rounds";
  std::cout << "\n";
  if (!args.states_file.empty()) {
    std::string out;
    for (mdp::StateIndex s = 0; s < m->num_states(); ++s) {
      if (r.region.Test(s)) out += std::to_string(s) + "\n";
    }
    if (absl::Status s = WriteTextFile(args.states_file, out); !s.ok()) return fail(s);
  }
  return 0;
}

}  // namespace

Subcommand AddReachCommand(CLI::App& app) {
  auto args = std::make_shared<ReachArgs>();
  CLI::App* reach = app.add_subcommand(
      "reach",
      "Qualitative reachability on a model (.json, .grid, or PRISM's -exportmodel .tra\n"
      "and .lab, optionally .xz-compressed): the almost-sure region (Pmax = 1, default) "
      "or\n"
      "the positive region (Pmax > 0) of reaching a labeled target, optionally avoiding "
      "a\n"
      "labeled set (!avoid U target).");
  reach->footer(
      "Example:\n"
      "  opportune reach --tra csma.tra.xz --lab csma.lab --target target --avoid avoid\n"
      "Prints the time of each phase and the region's size; --states writes the "
      "region's\n"
      "state indices (the model's own numbering, one a line) for comparison with PRISM.");
  reach
      ->add_option("--tra,--model", args->files.model,
                   "The model: .json, .grid, or PRISM's .tra (.tra.xz) with --lab")
      ->required();
  AddModelOptions(reach, args->files);
  reach->add_option("--target", args->target, "Label of the target states")->required();
  reach->add_option("--avoid", args->avoid, "Label of states to avoid (optional)");
  reach->add_flag("--positive", args->positive, "Positive region instead of almost-sure");
  reach->add_option("--states", args->states_file, "Write the region's states to FILE");
  return {reach, [args] { return RunReach(*args); }};
}

}  // namespace opportune::cli
