// SHA-256 content hashes (lowercase hex), incremental for chunked uploads. Uploads and
// models are content-addressed, so the hash must be collision-resistant: OpenSSL's.
#ifndef OPPORTUNE_SERVER_CONTENT_HASH_H_
#define OPPORTUNE_SERVER_CONTENT_HASH_H_

#include <memory>
#include <string>

#include "absl/strings/string_view.h"

struct evp_md_ctx_st;

namespace opportune::server {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void Update(absl::string_view bytes);
  std::string HexDigest();  // once; the object is spent afterwards

 private:
  evp_md_ctx_st* ctx_;
};

std::string Sha256Hex(absl::string_view bytes);
// 64 lowercase hex digits.
bool IsSha256Hex(absl::string_view text);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_CONTENT_HASH_H_
