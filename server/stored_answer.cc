#include "server/stored_answer.h"

#include <cstdint>
#include <utility>

#include "absl/strings/str_cat.h"
#include "google/protobuf/unknown_field_set.h"
#include "server/content_hash.h"

namespace opportune::server {
namespace {

constexpr int kFingerprintField = 100;
constexpr int kCreationField = 101;

void AppendVarint(uint64_t v, std::string& out) {
  while (v >= 0x80) {
    out += static_cast<char>((v & 0x7F) | 0x80);
    v >>= 7;
  }
  out += static_cast<char>(v);
}

}  // namespace

std::string UpdateFingerprint(const v1::GetActionRequest& update) {
  // Length-prefixed, so that no two payloads share a byte stream; hashed in one piece
  // (the same bytes as when they were hashed part by part, as stored fingerprints
  // were).
  std::string payload;
  payload.reserve(update.state().size() + update.action().size() + 48);
  absl::StrAppend(&payload, update.state().size(), ":", update.state(), ":",
                  update.action().size(), ":", update.action(),
                  update.resync() ? ":resync" : ":observe");
  return Sha256Hex(payload);
}

std::string CreationFingerprint(const v1::CreateRobotRequest& request,
                                absl::string_view robot_id) {
  if (request.request_id().empty()) return "";
  Sha256 hash;
  for (absl::string_view part :
       {absl::string_view(request.session_id()), robot_id,
        absl::string_view(request.request_id()), absl::string_view(request.state())}) {
    hash.Update(absl::StrCat(part.size(), ":"));
    hash.Update(part);
  }
  hash.Update(absl::StrCat("mode:", request.mode()));
  return hash.HexDigest();
}

std::string EncodeStoredAnswer(const v1::ActionResponse& response,
                               absl::string_view update_fingerprint,
                               absl::string_view creation_fingerprint) {
  std::string out = response.SerializeAsString();
  // A length-delimited field appended to a message's bytes is parsed as part of it.
  for (auto [field, value] : {std::pair{kFingerprintField, update_fingerprint},
                              std::pair{kCreationField, creation_fingerprint}}) {
    if (value.empty()) continue;
    AppendVarint((uint64_t(field) << 3) | 2, out);
    AppendVarint(value.size(), out);
    out.append(value.data(), value.size());
  }
  return out;
}

absl::StatusOr<StoredAnswer> DecodeStoredAnswer(absl::string_view bytes) {
  StoredAnswer answer;
  if (!answer.response.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) {
    return absl::DataLossError("a stored answer is unreadable");
  }
  google::protobuf::UnknownFieldSet* unknown =
      v1::ActionResponse::GetReflection()->MutableUnknownFields(&answer.response);
  for (int i = 0; i < unknown->field_count(); ++i) {
    const google::protobuf::UnknownField& f = unknown->field(i);
    if (f.type() != google::protobuf::UnknownField::TYPE_LENGTH_DELIMITED) continue;
    if (f.number() == kFingerprintField) answer.update = f.length_delimited();
    if (f.number() == kCreationField) answer.creation = f.length_delimited();
  }
  unknown->DeleteByNumber(kFingerprintField);  // never sent to clients
  unknown->DeleteByNumber(kCreationField);
  return answer;
}

}  // namespace opportune::server
