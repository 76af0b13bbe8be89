// The sequence rules of a robot's updates, apart from everything else: update seq
// current+1 applies, a repeat of the last update (same fingerprint) is answered again,
// anything else is refused with the seq to send (details expected_seq, current_seq).
#ifndef OPPORTUNE_SERVER_UPDATE_SEQUENCE_H_
#define OPPORTUNE_SERVER_UPDATE_SEQUENCE_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

enum class SequenceStep {
  kApply,   // seq == current + 1: decide and store it
  kReplay,  // the last update again: answer what was answered
};

// `last_fingerprint` is the applied update's UpdateFingerprint ("" when unknown, e.g.
// stored before fingerprints: any repeat of its seq replays). Refusals:
// SEQUENCE_REUSED (the last seq with another payload), STALE_SEQUENCE (older),
// SKIPPED_SEQUENCE (ahead), each FAILED_PRECONDITION on field `seq`.
absl::StatusOr<SequenceStep> CheckSequence(absl::string_view robot_id, uint64_t current,
                                           uint64_t seq,
                                           absl::string_view last_fingerprint,
                                           absl::string_view fingerprint);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_UPDATE_SEQUENCE_H_
