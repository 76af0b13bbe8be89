// Exports read back by independent readers: a small HOA v1 reader (Spot is not
// packaged for Debian 12, so autfilt cannot be run here) whose label evaluator must
// reproduce the automaton's transition function, nlohmann::json for JSON, and a count
// of DOT's nodes and edges.
#include <algorithm>
#include <cctype>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/automata/dfa_export.h"
#include "core/automata/translate.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "tests/support/lasso.h"
#include "tests/support/random_formula.h"

namespace opportune::automata {
namespace {

// Evaluates an HOA label expression ("0&!1 | t", parentheses allowed) on a letter.
class HoaLabel {
 public:
  HoaLabel(std::string text, Label letter) : s_(std::move(text)), letter_(letter) {}
  bool Eval(bool& ok) {
    const bool v = Or(ok);
    Skip();
    if (pos_ != s_.size()) ok = false;
    return v;
  }

 private:
  void Skip() {
    while (pos_ < s_.size() && s_[pos_] == ' ') ++pos_;
  }
  bool Or(bool& ok) {
    bool v = And(ok);
    for (Skip(); pos_ < s_.size() && s_[pos_] == '|'; Skip()) {
      ++pos_;
      v = And(ok) || v;
    }
    return v;
  }
  bool And(bool& ok) {
    bool v = Not(ok);
    for (Skip(); pos_ < s_.size() && s_[pos_] == '&'; Skip()) {
      ++pos_;
      v = Not(ok) && v;
    }
    return v;
  }
  bool Not(bool& ok) {
    Skip();
    if (pos_ < s_.size() && s_[pos_] == '!') {
      ++pos_;
      return !Not(ok);
    }
    if (pos_ < s_.size() && s_[pos_] == '(') {
      ++pos_;
      const bool v = Or(ok);
      Skip();
      if (pos_ >= s_.size() || s_[pos_] != ')') ok = false;
      ++pos_;
      return v;
    }
    if (pos_ < s_.size() && (s_[pos_] == 't' || s_[pos_] == 'f'))
      return s_[pos_++] == 't';
    size_t end = pos_;
    while (end < s_.size() && std::isdigit(static_cast<unsigned char>(s_[end]))) ++end;
    int ap = -1;
    if (end == pos_ || !absl::SimpleAtoi(s_.substr(pos_, end - pos_), &ap)) ok = false;
    pos_ = end;
    return ap >= 0 && ((letter_ >> ap) & 1) != 0;
  }
  std::string s_;
  Label letter_;
  size_t pos_ = 0;
};

struct HoaAutomaton {
  std::map<std::string, std::string> header;
  std::vector<std::string> aps;
  int num_states = -1;
  int start = -1;
  std::vector<bool> accepting;
  std::vector<std::vector<std::pair<std::string, int>>> edges;  // (label, target)
};

// Reads the subset of HOA v1 that explicit-label deterministic automata use; every
// deviation from the format is a test failure.
HoaAutomaton ReadHoa(const std::string& text) {
  HoaAutomaton a;
  std::istringstream in(text);
  std::string line;
  bool body = false;
  bool ended = false;
  int current = -1;
  EXPECT_TRUE(std::getline(in, line) && line == "HOA: v1") << "first line: " << line;
  while (std::getline(in, line)) {
    if (line == "--BODY--") {
      body = true;
      EXPECT_GT(a.num_states, 0);
      a.accepting.assign(a.num_states, false);
      a.edges.resize(a.num_states);
      continue;
    }
    if (line == "--END--") {
      ended = true;
      break;
    }
    if (!body) {
      const size_t colon = line.find(": ");
      EXPECT_NE(colon, std::string::npos) << line;
      if (colon == std::string::npos) continue;
      const std::string key = line.substr(0, colon);
      const std::string value = line.substr(colon + 2);
      a.header[key] = value;
      if (key == "States") a.num_states = std::stoi(value);
      if (key == "Start") a.start = std::stoi(value);
      if (key == "AP") {
        const int count = std::stoi(value.substr(0, value.find(' ')));
        for (size_t i = value.find('"'); i != std::string::npos;) {
          const size_t close = value.find('"', i + 1);
          a.aps.push_back(value.substr(i + 1, close - i - 1));
          i = value.find('"', close + 1);
        }
        EXPECT_EQ(static_cast<int>(a.aps.size()), count) << line;
      }
      continue;
    }
    if (absl::StartsWith(line, "State: ")) {
      const int q = std::stoi(line.substr(7));
      EXPECT_EQ(q, current + 1) << "states out of order: " << line;
      current = q;
      if (q < 0 || q >= a.num_states) {
        ADD_FAILURE() << "state out of range: " << line;
        break;
      }
      a.accepting[q] = absl::StrContains(line, "{0}");
      continue;
    }
    const size_t close = line.find(']');
    if (line.empty() || line[0] != '[' || close == std::string::npos || current < 0) {
      ADD_FAILURE() << "not an edge line: " << line;
      continue;
    }
    int target = -1;
    EXPECT_TRUE(absl::SimpleAtoi(line.substr(close + 1), &target)) << line;
    a.edges[current].emplace_back(line.substr(1, close - 1), target);
  }
  EXPECT_TRUE(ended) << "missing --END--";
  EXPECT_EQ(current, a.num_states - 1) << "not every state has a State: line";
  return a;
}

// The HOA text describes exactly `dfa`: same APs, start, acceptance, and for every
// state and letter exactly one edge label holds, leading to the DFA's successor.
void ExpectHoaDescribes(const Dfa& dfa) {
  const std::string text = ToHoa(dfa);
  const HoaAutomaton a = ReadHoa(text);
  ASSERT_EQ(a.num_states, dfa.num_states()) << text;
  EXPECT_EQ(a.start, static_cast<int>(dfa.initial()));
  EXPECT_EQ(a.aps, dfa.propositions());
  EXPECT_EQ(a.header.at("Acceptance"), "1 Inf(0)");
  EXPECT_EQ(a.header.at("acc-name"), "Buchi");
  for (const char* p : {"deterministic", "complete", "terminal", "state-acc"}) {
    EXPECT_TRUE(absl::StrContains(a.header.at("properties"), p)) << p;
  }
  const Label letters = Label{1} << dfa.propositions().size();
  for (StateId q = 0; q < static_cast<StateId>(dfa.num_states()); ++q) {
    EXPECT_EQ(a.accepting[q], dfa.IsAccepting(q));
    for (Label l = 0; l < letters; ++l) {
      int holding = 0;
      int target = -1;
      for (const auto& [label, t] : a.edges[q]) {
        bool ok = true;
        if (HoaLabel(label, l).Eval(ok)) {
          ++holding;
          target = t;
        }
        ASSERT_TRUE(ok) << "malformed label [" << label << "]";
      }
      ASSERT_EQ(holding, 1) << "state " << q << " letter " << l << "\n" << text;
      EXPECT_EQ(target, static_cast<int>(dfa.Successor(q, l)));
    }
  }
}

TEST(Export, HoaDescribesTheAutomaton) {
  for (const char* f :
       {"F a & F b", "true", "false", "!(o1 | o2) U a", "F p | F !p",
        "(a & X b) | (a & X !b)", "((a U b) U c) U d", "F \"F\" & X \"x y\""}) {
    SCOPED_TRACE(f);
    absl::StatusOr<Dfa> dfa = TranslateScLtl(f);
    ASSERT_TRUE(dfa.ok()) << dfa.status();
    ExpectHoaDescribes(*dfa);
  }
  std::mt19937_64 rng(11);
  for (int i = 0; i < 300; ++i) {
    const std::string f =
        testing::Print(testing::RandomScLtl(rng, 3, 10), {"a", "b", "c"}, 1);
    SCOPED_TRACE(f);
    absl::StatusOr<Dfa> dfa = TranslateScLtl(f);
    ASSERT_TRUE(dfa.ok()) << dfa.status();
    ExpectHoaDescribes(*dfa);
  }
}

TEST(Export, HoaHeaderForTheConjunction) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl("F a & F b");
  ASSERT_TRUE(dfa.ok());
  const std::string hoa = ToHoa(*dfa);
  EXPECT_TRUE(absl::StartsWith(hoa,
                               "HOA: v1\nname: \"F a & F b\"\nStates: 4\nStart: 0\n"
                               "AP: 2 \"a\" \"b\"\n"))
      << hoa;
  EXPECT_TRUE(absl::EndsWith(hoa, "--END--\n"));
}

TEST(Export, JsonRoundTripsTheTransitionFunction) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl("!(b | c) U a & F d");
  ASSERT_TRUE(dfa.ok());
  const nlohmann::json doc = nlohmann::json::parse(ToJson(*dfa));
  EXPECT_EQ(doc["num_states"], dfa->num_states());
  EXPECT_EQ(doc["num_edges"], dfa->num_edges());
  EXPECT_EQ(doc["initial"], dfa->initial());
  EXPECT_EQ(doc["propositions"].get<std::vector<std::string>>(), dfa->propositions());
  const auto& props = dfa->propositions();
  auto bit = [&](const std::string& name) {
    return Label{1} << (std::find(props.begin(), props.end(), name) - props.begin());
  };
  // Every state once, in order, with all its edges: an empty or partial array fails here.
  ASSERT_EQ(doc["states"].size(), dfa->num_states());
  size_t edges = 0;
  StateId expected_id = 0;
  for (const auto& state : doc["states"]) {
    const StateId q = state["id"];
    ASSERT_EQ(q, expected_id++);
    edges += state["edges"].size();
    EXPECT_EQ(state["accepting"], dfa->IsAccepting(q));
    for (Label l = 0; l < (Label{1} << props.size()); ++l) {
      int matches = 0;
      for (const auto& edge : state["edges"]) {
        bool edge_holds = false;
        for (const auto& cube : edge["cubes"]) {
          bool holds = true;
          for (const auto& p : cube["true"]) holds = holds && (l & bit(p)) != 0;
          for (const auto& p : cube["false"]) holds = holds && (l & bit(p)) == 0;
          edge_holds = edge_holds || holds;
        }
        if (edge_holds) {
          ++matches;
          EXPECT_EQ(edge["target"], dfa->Successor(q, l));
        }
      }
      EXPECT_EQ(matches, 1);
    }
  }
  EXPECT_EQ(edges, dfa->num_edges());
}

TEST(Export, JsonIsValidForAnyPropositionNameAndNearTheSizeOfHoa) {
  // Quoted propositions may hold quotes' neighbours, backslashes, controls, é and bytes
  // that are no UTF-8; the JSON must parse and name each recognisably.
  absl::StatusOr<Dfa> dfa = TranslateScLtl(
      "F \"back\\slash\" & F \"tab\there\" & F \"ctl\x01\" & "
      "F \"caf\xc3\xa9\" & F \"bad\xff\"");
  ASSERT_TRUE(dfa.ok()) << dfa.status();
  const nlohmann::json doc = nlohmann::json::parse(ToJson(*dfa));
  std::vector<std::string> names = doc["propositions"].get<std::vector<std::string>>();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"back\\slash", "bad\\xff", "caf\xc3\xa9",
                                             "ctl\\x01", "tab\there"}));
  // Compact and streamed: for 2^10 states the JSON stays within a small factor of the
  // HOA text (pretty-printed through a DOM it was 15 times larger; now about 5).
  std::string conjunction = "F p0";
  for (int i = 1; i < 10; ++i) absl::StrAppend(&conjunction, " & F p", i);
  absl::StatusOr<Dfa> big = TranslateScLtl(conjunction);
  ASSERT_TRUE(big.ok());
  const std::string json = ToJson(*big);
  EXPECT_LE(json.size(), 8 * ToHoa(*big).size());
  EXPECT_EQ(nlohmann::json::parse(json)["states"].size(), big->num_states());
}

TEST(Export, DotHasOneLinePerStateAndEdge) {
  absl::StatusOr<Dfa> dfa = TranslateScLtl("a U (b U c)");
  ASSERT_TRUE(dfa.ok());
  const std::string dot = ToDot(*dfa);
  EXPECT_TRUE(absl::StartsWith(dot, "digraph dfa {"));
  const std::vector<std::string> lines = absl::StrSplit(dot, '\n');
  size_t arrows = 0;
  size_t accepting = 0;
  for (const std::string& l : lines) {
    arrows += absl::StrContains(l, " -> ") ? 1 : 0;
    accepting += absl::StrContains(l, "doublecircle") ? 1 : 0;
  }
  EXPECT_EQ(arrows, dfa->num_edges() + 1);  // + the arrow from the start point
  EXPECT_EQ(accepting, 1u);
}

}  // namespace
}  // namespace opportune::automata
