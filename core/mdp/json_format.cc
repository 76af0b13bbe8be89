#include "core/mdp/json_format.h"

#include <cstdint>
#include <limits>

#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "nlohmann/json.hpp"

namespace opportune::mdp {
namespace {

using nlohmann::json;

absl::Status Bad(absl::string_view name, absl::string_view path, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": ", path, ": ", what));
}

}  // namespace

absl::StatusOr<Mdp> ParseMdpJson(absl::string_view text, absl::string_view name,
                                 std::function<bool()> should_stop, size_t max_bytes) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return absl::InvalidArgumentError(absl::StrCat(
        name, ": byte ", e.byte, ": not valid JSON (", QuoteExcerpt(e.what(), 160), ")"));
  } catch (const json::exception& e) {
    // out_of_range: a number beyond double's range (1e309); nlohmann refuses it.
    return absl::InvalidArgumentError(absl::StrCat(name, ": not a usable JSON model (",
                                                   QuoteExcerpt(e.what(), 160), ")"));
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(
        absl::StrCat(name, ": the JSON document does not fit in memory"));
  }
  if (!doc.is_object()) return Bad(name, "(top level)", "expected an object");
  std::vector<std::string> props;
  if (doc.contains("propositions")) {
    const json& p = doc["propositions"];
    if (!p.is_array()) return Bad(name, "propositions", "expected an array of names");
    for (size_t i = 0; i < p.size(); ++i) {
      if (!p[i].is_string()) {
        return Bad(name, absl::StrCat("propositions[", i, "]"), "expected a string");
      }
      props.push_back(p[i].get<std::string>());
      for (size_t j = 0; j < i; ++j) {
        if (props[j] == props[i]) {
          return Bad(name, absl::StrCat("propositions[", i, "]"),
                     absl::StrCat("`", QuoteExcerpt(props[i]), "` is declared twice"));
        }
      }
    }
    if (props.size() > 64) return Bad(name, "propositions", "at most 64 are supported");
  }
  if (!doc.contains("states") || !doc["states"].is_array()) {
    return Bad(name, "states", "expected an array of states");
  }
  const json& states = doc["states"];
  MdpBuilder::Options options;
  options.should_stop = std::move(should_stop);
  options.max_bytes = max_bytes;
  MdpBuilder builder(props, options);
  size_t num_variables = 0;
  if (doc.contains("variables")) {
    const json& v = doc["variables"];
    if (!v.is_array()) return Bad(name, "variables", "expected an array of names");
    std::vector<std::string> names;
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string() || v[i].get<std::string>().empty()) {
        return Bad(name, absl::StrCat("variables[", i, "]"), "expected a name");
      }
      names.push_back(v[i].get<std::string>());
    }
    if (absl::Status s = CheckVariableNames(names); !s.ok()) {
      return Bad(name, "variables", s.message());
    }
    num_variables = names.size();
    builder.SetVariables(std::move(names));
  }
  if (absl::Status s = builder.Reserve(states.size(), states.size(), states.size(),
                                       num_variables, name);
      !s.ok()) {
    return s;
  }
  std::vector<int32_t> values;
  for (size_t s = 0; s < states.size() && !builder.stopped(); ++s) {
    const std::string path = absl::StrCat("states[", s, "]");
    const json& state = states[s];
    if (!state.is_object()) return Bad(name, path, "expected an object");
    Label label = 0;
    if (state.contains("labels")) {
      const json& labels = state["labels"];
      if (!labels.is_array())
        return Bad(name, path + ".labels", "expected an array of names");
      for (size_t k = 0; k < labels.size(); ++k) {
        const std::string lpath = absl::StrCat(path, ".labels[", k, "]");
        if (!labels[k].is_string()) return Bad(name, lpath, "expected a string");
        const std::string l = labels[k].get<std::string>();
        int index = -1;
        for (size_t i = 0; i < props.size(); ++i) {
          if (props[i] == l) index = static_cast<int>(i);
        }
        if (index < 0) {
          return Bad(
              name, lpath,
              absl::StrCat("`", QuoteExcerpt(l), "` is not a declared proposition"));
        }
        label |= Label{1} << index;
      }
    }
    builder.AddState(label);
    if (num_variables > 0) {
      const std::string vpath = path + ".values";
      if (!state.contains("values") || !state["values"].is_array() ||
          state["values"].size() != num_variables) {
        return Bad(name, vpath,
                   absl::StrCat("expected an array of ", num_variables,
                                " integers, one per variable"));
      }
      values.clear();
      for (const json& v : state["values"]) {
        if (!v.is_number_integer() || v.get<int64_t>() < INT32_MIN ||
            v.get<int64_t>() > INT32_MAX) {
          return Bad(name, vpath, "expected 32-bit integers");
        }
        values.push_back(static_cast<int32_t>(v.get<int64_t>()));
      }
      builder.SetValuation(static_cast<StateIndex>(s), values);
    }
    if (!state.contains("choices") || !state["choices"].is_array()) {
      return Bad(name, path + ".choices", "expected an array of choices");
    }
    const json& choices = state["choices"];
    for (size_t c = 0; c < choices.size(); ++c) {
      const std::string cpath = absl::StrCat(path, ".choices[", c, "]");
      const json& choice = choices[c];
      if (!choice.is_object()) return Bad(name, cpath, "expected an object");
      std::string action;
      if (choice.contains("action")) {
        if (!choice["action"].is_string())
          return Bad(name, cpath + ".action", "expected a string");
        action = choice["action"].get<std::string>();
      }
      builder.AddChoice(action);
      if (!choice.contains("transitions") || !choice["transitions"].is_array()) {
        return Bad(name, cpath + ".transitions",
                   "expected an array of [successor, probability]");
      }
      const json& ts = choice["transitions"];
      for (size_t t = 0; t < ts.size(); ++t) {
        const std::string tpath = absl::StrCat(cpath, ".transitions[", t, "]");
        if (!ts[t].is_array() || ts[t].size() != 2 || !ts[t][0].is_number_unsigned() ||
            !ts[t][1].is_number()) {
          return Bad(name, tpath, "expected [successor, probability] with a state index");
        }
        const uint64_t target = ts[t][0].get<uint64_t>();
        if (target >= std::numeric_limits<StateIndex>::max()) {
          return Bad(name, tpath, "successor out of range");
        }
        builder.AddTransition(static_cast<StateIndex>(target), ts[t][1].get<double>());
      }
    }
  }
  if (builder.stopped()) return std::move(builder).Build();  // CANCELLED
  if (!doc.contains("initial") || !doc["initial"].is_array()) {
    return Bad(name, "initial", "expected an array of initial state indices");
  }
  for (size_t i = 0; i < doc["initial"].size(); ++i) {
    const json& s = doc["initial"][i];
    if (!s.is_number_unsigned() ||
        s.get<uint64_t>() >= std::numeric_limits<StateIndex>::max()) {
      return Bad(name, absl::StrCat("initial[", i, "]"), "expected a state index");
    }
    builder.AddInitialState(s.get<StateIndex>());
  }
  absl::StatusOr<Mdp> m = std::move(builder).Build();
  if (!m.ok()) return Bad(name, "model", m.status().message());
  return m;
}

std::string MdpToJson(const Mdp& m) {
  json states = json::array();
  for (StateIndex s = 0; s < m.num_states(); ++s) {
    json labels = json::array();
    for (size_t i = 0; i < m.propositions().size(); ++i) {
      if (((m.label(s) >> i) & 1) != 0) labels.push_back(m.propositions()[i]);
    }
    json choices = json::array();
    // JSON models name actions uniquely per state; PRISM's may repeat or omit them, so
    // clashing names get their choice's position: "send#1".
    auto unique_name = [&](ChoiceIndex c) {
      for (ChoiceIndex d = m.choice_begin(s); d < m.choice_end(s); ++d) {
        if (d != c && m.action(d) == m.action(c)) {
          return absl::StrCat(m.action(c), "#", c - m.choice_begin(s));
        }
      }
      return m.action(c);
    };
    for (ChoiceIndex c = m.choice_begin(s); c < m.choice_end(s); ++c) {
      json ts = json::array();
      for (size_t t = m.transition_begin(c); t < m.transition_end(c); ++t) {
        ts.push_back(json::array({m.successor(t), m.probability(t)}));
      }
      choices.push_back({{"action", unique_name(c)}, {"transitions", ts}});
    }
    json state = {{"labels", labels}, {"choices", choices}};
    if (!m.variables().empty()) {
      state["values"] =
          std::vector<int32_t>(m.valuation(s).begin(), m.valuation(s).end());
    }
    states.push_back(std::move(state));
  }
  json doc = {{"propositions", m.propositions()},
              {"initial", m.initial_states()},
              {"states", states}};
  if (!m.variables().empty()) doc["variables"] = m.variables();
  return doc.dump() + "\n";
}

}  // namespace opportune::mdp
