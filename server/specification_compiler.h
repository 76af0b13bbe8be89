// A session's specification text -> its preference automaton, through a cache that all
// sessions share (a second session with an equal specification compiles nothing), and
// the ValidateSpecification answer.
#ifndef OPPORTUNE_SERVER_SPECIFICATION_COMPILER_H_
#define OPPORTUNE_SERVER_SPECIFICATION_COMPILER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/preferences/preference_automaton.h"
#include "opportune/v1/opportune.pb.h"
#include "server/call_context.h"
#include "server/lru_cache.h"

namespace opportune::server {

// The key under which equal specifications share an automaton (and plans): the
// canonical hash, plus the outcomes' names, which the automaton's node names show.
std::string SpecificationKey(const preferences::PreferenceOrder& order);

class SpecificationCompiler {
 public:
  explicit SpecificationCompiler(uint64_t cache_bytes) : automata_(cache_bytes) {}

  struct Compiled {
    std::shared_ptr<const preferences::PreferenceAutomaton> automaton;
    bool cache_hit = false;
  };
  // Errors name `field`.text: BAD_SPECIFICATION for the text's faults,
  // SPECIFICATION_TOO_LARGE for the implementation's limits; a stop is the call's status.
  absl::StatusOr<Compiled> Compile(const v1::Specification& spec,
                                   const std::string& field,
                                   const StopFn& stop = nullptr);

  // A rejected specification is a response with its error and position; a stopped call
  // (deadline, cancellation, drain, the work limit) is that status.
  absl::StatusOr<v1::ValidateSpecificationResponse> Validate(
      const v1::Specification& spec, const StopFn& stop);

  CacheCounts Counts() const { return automata_.Counts(); }

 private:
  LruCache<preferences::PreferenceAutomaton> automata_;
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SPECIFICATION_COMPILER_H_
