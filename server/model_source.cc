#include "server/model_source.h"

#include "absl/strings/str_cat.h"
#include "core/mdp/gridworld.h"
#include "core/mdp/json_format.h"
#include "core/mdp/prism_explicit.h"
#include "proto/status_details.h"
#include "server/content_hash.h"

namespace opportune::server {

using rpc::WithField;
using rpc::WithReason;
namespace {

// The bytes of one file and their hash; `optional` files may be absent.
absl::Status Resolve(const v1::Content& content, const std::string& field, bool optional,
                     SessionStore& store, std::string& bytes, std::string& sha256) {
  switch (content.source_case()) {
    case v1::Content::kInline:
      bytes = content.inline_();
      sha256 = Sha256Hex(bytes);
      return absl::OkStatus();
    case v1::Content::kBlobSha256: {
      if (!IsSha256Hex(content.blob_sha256())) {
        return WithReason(WithField(absl::InvalidArgumentError(absl::StrCat(
                                        "`", content.blob_sha256(),
                                        "` is not a SHA-256 (64 lowercase hex digits)")),
                                    field + ".blob_sha256"),
                          "BAD_MODEL");
      }
      absl::StatusOr<std::string> blob = store.GetBlob(content.blob_sha256());
      if (!blob.ok()) {
        absl::Status s = WithField(blob.status(), field + ".blob_sha256");
        if (blob.status().code() == absl::StatusCode::kNotFound) {
          return WithReason(s, "BLOB_NOT_FOUND");
        }
        // The store's own reason (STORE_UNAVAILABLE, ...) says what a client can do.
        return rpc::ReasonOf(s).empty() ? WithReason(s, "STORE_ERROR") : s;
      }
      bytes = *std::move(blob);
      sha256 = content.blob_sha256();
      return absl::OkStatus();
    }
    case v1::Content::SOURCE_NOT_SET:
      if (optional) return absl::OkStatus();
      return WithReason(
          WithField(absl::InvalidArgumentError(
                        "missing file: give `inline` bytes or a `blob_sha256`"),
                    field),
          "BAD_MODEL");
  }
  return absl::InternalError("unknown content source");
}

}  // namespace

absl::StatusOr<ResolvedModel> ResolveModel(const v1::ModelSource& source,
                                           SessionStore& store, uint64_t max_bytes,
                                           const std::string& field) {
  ResolvedModel m;
  std::string h1;
  std::string h2;
  std::string h3;
  absl::Status s;
  switch (source.format_case()) {
    case v1::ModelSource::kJson:
      m.format = "json";
      s = Resolve(source.json(), field + ".json", false, store, m.tra_or_text, h1);
      break;
    case v1::ModelSource::kGridworld:
      m.format = "gridworld";
      s = Resolve(source.gridworld(), field + ".gridworld", false, store, m.tra_or_text,
                  h1);
      break;
    case v1::ModelSource::kPrism:
      m.format = "prism";
      s = Resolve(source.prism().tra(), field + ".prism.tra", false, store, m.tra_or_text,
                  h1);
      if (s.ok())
        s = Resolve(source.prism().lab(), field + ".prism.lab", false, store, m.lab, h2);
      if (s.ok())
        s = Resolve(source.prism().sta(), field + ".prism.sta", true, store, m.sta, h3);
      break;
    case v1::ModelSource::FORMAT_NOT_SET:
      return WithReason(
          WithField(absl::InvalidArgumentError(
                        "missing model: give `json`, `gridworld` or `prism` files"),
                    field),
          "BAD_MODEL");
  }
  if (!s.ok()) return s;
  m.bytes = m.tra_or_text.size() + m.lab.size() + m.sta.size();
  if (m.bytes > max_bytes) {
    return WithReason(WithField(absl::ResourceExhaustedError(absl::StrCat(
                                    "the model has ", m.bytes,
                                    " bytes; this server accepts at most ", max_bytes)),
                                field),
                      "MODEL_TOO_LARGE", {{"max_bytes", absl::StrCat(max_bytes)}});
  }
  m.sha256 = Sha256Hex(absl::StrCat(m.format, ":", h1, ":", h2, ":", h3));
  return m;
}

absl::StatusOr<mdp::Mdp> ParseModel(const ResolvedModel& model,
                                    const std::function<absl::Status()>& stop,
                                    uint64_t max_bytes, const std::string& field) {
  absl::Status stopped;
  std::function<bool()> should_stop;
  if (stop) {
    should_stop = [&] {
      stopped = stop();
      return !stopped.ok();
    };
  }
  absl::StatusOr<mdp::Mdp> m;
  std::string where = field;
  if (model.format == "json") {
    where += ".json";
    m = mdp::ParseMdpJson(model.tra_or_text, "model.json", should_stop, max_bytes);
  } else if (model.format == "gridworld") {
    where += ".gridworld";
    absl::StatusOr<mdp::GridworldSpec> spec =
        mdp::ParseGridworld(model.tra_or_text, "model.grid");
    m = spec.ok() ? mdp::BuildGridworld(*spec, should_stop, max_bytes)
                  : absl::StatusOr<mdp::Mdp>(spec.status());
  } else {
    where += ".prism";
    m = mdp::ParsePrismExplicit(model.tra_or_text, model.lab, model.sta, should_stop,
                                max_bytes);
  }
  if (!stopped.ok()) {
    return rpc::WithMessageSuffix(stopped, "(while building the model)");
  }
  if (!m.ok()) {
    if (m.status().code() == absl::StatusCode::kResourceExhausted) {
      return WithReason(WithField(m.status(), where), "MODEL_TOO_LARGE",
                        {{"max_memory_bytes", absl::StrCat(max_bytes)}});
    }
    return WithReason(WithField(absl::InvalidArgumentError(m.status().message()), where),
                      "BAD_MODEL");
  }
  if (m->initial_states().empty()) {
    return WithReason(
        WithField(absl::InvalidArgumentError("the model has no initial state"), where),
        "BAD_MODEL");
  }
  return m;
}

}  // namespace opportune::server
