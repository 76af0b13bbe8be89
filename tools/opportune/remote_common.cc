#include "tools/opportune/remote_common.h"

#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/util/outward_decimal.h"
#include "proto/status_details.h"
#include "tools/opportune/cli_util.h"

namespace opportune::cli {

int FailRemote(absl::string_view command, const absl::Status& s) {
  std::string text = std::string(s.message());
  if (const std::string reason = rpc::ReasonOf(s); !reason.empty()) {
    absl::StrAppend(&text, " [", reason, "]");
  }
  if (const std::string field = rpc::FieldOf(s); !field.empty()) {
    absl::StrAppend(&text, " (field ", field, ")");
  }
  return Fail(command,
              absl::Status(s.code(),
                           absl::StrCat(absl::StatusCodeToString(s.code()), ": ", text)));
}

int WithClient(absl::string_view command, const client::ClientOptions& options,
               absl::FunctionRef<absl::Status(client::Client&)> call) {
  absl::StatusOr<std::unique_ptr<client::Client>> c = client::Client::Connect(options);
  if (!c.ok()) return FailRemote(command, c.status());
  if (absl::Status s = call(**c); !s.ok()) return FailRemote(command, s);
  return 0;
}

void AddOpportunism(CLI::App* cmd, RemoteArgs& args) {
  cmd->add_option("--opportunism", args.opportunism,
                  "qualitative (SASI, else SPI with --positive) or max-probability "
                  "(SASI, else the SPI action with the best probability of an "
                  "improvement)")
      ->check(CLI::IsMember({"qualitative", "max-probability"}));
}

void AddPageSize(CLI::App* cmd, RemoteArgs& args) {
  cmd->add_option("--page-size", args.page_size,
                  "Items asked for per call; every page is listed (the server sends at "
                  "most 1000 a page)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 30));
}

v1::Mode ModeOf(const RemoteArgs& args, v1::Mode otherwise) {
  if (args.opportunism == "max-probability") return v1::MODE_MAX_PROBABILITY;
  return args.positive ? v1::MODE_ALLOW_POSITIVE : otherwise;
}

const char* RuleText(v1::Rule rule) {
  switch (rule) {
    case v1::RULE_SASI:
      return "SASI";
    case v1::RULE_SPI:
      return "SPI";
    case v1::RULE_ALMOST_SURE:
      return "almost-sure";
    case v1::RULE_NO_WINNING_ACTION:
      return "no winning action";
    default:
      return "?";
  }
}

std::string List(const google::protobuf::RepeatedPtrField<std::string>& items) {
  return absl::StrCat("[", absl::StrJoin(items, ", "), "]");
}

void PrintDecision(const v1::Decision& d, absl::string_view indent) {
  std::cout << indent << "rule:        " << RuleText(d.rule()) << "\n"
            << indent << "do:          " << d.action()
            << "   (allowed: " << absl::StrJoin(d.actions(), ", ") << ")\n"
            << indent << "secured now: " << List(d.secured()) << "\n";
  if (!d.aim().empty()) {
    std::cout << indent << "aims at:     " << d.aim() << "\n";
  } else if (d.improvement_targets_size() > 0) {
    std::cout << indent << "improves to: one of " << List(d.improvement_targets())
              << "\n";
  }
  std::cout << indent << "improvements in sequence: " << d.guaranteed() << " guaranteed, "
            << d.possible() << " possible\n";
  if (d.has_improvement_probability()) {  // as `opportune plan --probabilities` prints
    const v1::ProbabilityBounds& p = d.improvement_probability();
    std::cout << indent << "p*:          " << RoundDown(p.lower()) << " (in "
              << OutwardInterval(p.lower(), p.upper()) << ")\n";
  }
  std::vector<std::string> per_node;
  for (const v1::NodeProbability& n : d.node_probabilities()) {
    per_node.push_back(
        absl::StrCat(n.node(), " in ",
                     OutwardInterval(n.probability().lower(), n.probability().upper())));
  }
  if (!per_node.empty()) {
    std::cout << indent << "p*_W:        " << absl::StrJoin(per_node, ", ") << "\n";
  }
  std::cout << indent << "why:         " << d.explanation() << "\n";
}

void PrintSession(const v1::Session& s) {
  std::cout << "session " << s.id() << (s.display_name().empty() ? "" : " (")
            << s.display_name() << (s.display_name().empty() ? "" : ")") << "\n";
  if (!s.solved()) {
    std::cout << "  not solved yet (restored; solved again on first use), " << s.robots()
              << " robots\n";
    return;
  }
  const v1::Sizes& z = s.sizes();
  std::cout << "  model: " << z.model_states() << " states, " << z.model_transitions()
            << " transitions; product: " << z.product_states() << " states, "
            << z.product_transitions() << " transitions; " << z.preference_nodes()
            << " preference nodes\n"
            << "  automaton " << (s.automaton_cache_hit() ? "from the cache" : "compiled")
            << ", solution " << (s.plan_cache_hit() ? "from the cache" : "solved")
            << absl::StrFormat(" in %.1f ms", s.solve_seconds() * 1e3) << "; "
            << s.robots() << " robots\n";
  for (const v1::PreferenceNodeInfo& n : s.nodes()) {
    std::vector<std::string> better;
    for (int b : n.better()) better.push_back(s.nodes(b).name());
    std::cout << "  node " << n.id() << ": " << n.name();
    if (!better.empty())
      std::cout << "  (worse than " << absl::StrJoin(better, ", ") << ")";
    std::cout << "\n";
  }
  for (const v1::StartSummary& st : s.initial()) {
    std::cout << "  from " << st.state() << ": secures " << List(st.securable()) << " ("
              << RuleText(st.rule()) << ", " << st.action() << "), " << st.guaranteed()
              << " improvements guaranteed, " << st.possible() << " possible";
    if (st.has_improvement_probability()) {
      std::cout << ", p* in "
                << OutwardInterval(st.improvement_probability().lower(),
                                   st.improvement_probability().upper());
    }
    std::cout << "\n";
  }
}

void AddConnection(CLI::App* cmd, client::ClientOptions& c) {
  cmd->add_option("--server", c.target, "Server address HOST:PORT")
      ->envname("OPPORTUNE_SERVER")
      ->capture_default_str();
  cmd->add_option("--token", c.token, "Bearer token")->envname("OPPORTUNE_TOKEN");
  cmd->add_option("--tls-ca", c.tls_ca, "Use TLS; trust this CA (PEM)");
  cmd->add_option("--tls-cert", c.tls_cert, "Client certificate (PEM) for mutual TLS");
  cmd->add_option("--tls-key", c.tls_key, "Client key (PEM) for mutual TLS");
  cmd->add_option("--tls-server-name", c.tls_server_name,
                  "Name to check in the server's certificate");
}

}  // namespace opportune::cli
