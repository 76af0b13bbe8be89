#include "server/specification_compiler.h"

#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/automata/translate.h"
#include "core/preferences/preference_export.h"
#include "core/preferences/specification.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/service_errors.h"

namespace opportune::server {
namespace {

using preferences::PreferenceAutomaton;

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

std::string SpecificationKey(const preferences::PreferenceOrder& order) {
  std::string key = order.hash();
  for (int i = 0; i < order.size(); ++i)
    absl::StrAppend(&key, "|", order.outcome(i).Label());
  return key;
}

absl::StatusOr<SpecificationCompiler::Compiled> SpecificationCompiler::Compile(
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

absl::StatusOr<v1::ValidateSpecificationResponse> SpecificationCompiler::Validate(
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

}  // namespace opportune::server
