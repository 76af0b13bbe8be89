// Turns a request's ModelSource into an MDP: resolves every file (inline bytes or an
// uploaded blob), enforces the size limit, hashes the model (format and the files'
// SHA-256, so an inline model and the same model uploaded hash alike) and parses it
// with the core readers. Errors carry the request field at fault.
#ifndef OPPORTUNE_SERVER_MODEL_SOURCE_H_
#define OPPORTUNE_SERVER_MODEL_SOURCE_H_

#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "core/mdp/mdp.h"
#include "opportune/v1/opportune.pb.h"
#include "server/session_store.h"

namespace opportune::server {

struct ResolvedModel {
  std::string format;  // "json", "gridworld", "prism"
  std::string sha256;  // of the format and the files' hashes
  uint64_t bytes = 0;
  std::string tra_or_text;
  std::string lab;
  std::string sta;
};

// `field` is the request's path to the source ("model").
absl::StatusOr<ResolvedModel> ResolveModel(const v1::ModelSource& source,
                                           SessionStore& store, uint64_t max_bytes,
                                           const std::string& field = "model");

// `stop` is polled while parsing and building; its status ends the parse, marked
// "(while building the model)". A model that would take more than `max_bytes` of
// memory is RESOURCE_EXHAUSTED / MODEL_TOO_LARGE before it is built.
absl::StatusOr<mdp::Mdp> ParseModel(const ResolvedModel& model,
                                    const std::function<absl::Status()>& stop = nullptr,
                                    uint64_t max_bytes = mdp::kDefaultModelMemoryBytes,
                                    const std::string& field = "model");

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_MODEL_SOURCE_H_
