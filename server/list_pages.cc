#include "server/list_pages.h"

#include <algorithm>
#include <cstddef>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "core/util/bounded_text.h"
#include "proto/status_details.h"
#include "server/content_hash.h"
#include "server/service_errors.h"

namespace opportune::server {
namespace {

constexpr char kTokenVersion = 1;
constexpr size_t kChecksumBytes = 4;

// The first bytes of the payload's SHA-256: a damaged or edited token is refused
// instead of listing from somewhere else. (Not a secret: tokens only say where a
// listing of what the caller may see goes on.)
std::string TokenChecksum(absl::string_view payload) {
  return absl::HexStringToBytes(Sha256Hex(payload).substr(0, 2 * kChecksumBytes));
}

absl::string_view ListingMethod(Listing listing) {
  return listing == Listing::kSessions ? "ListSessions" : "ListRobots";
}

absl::Status BadPageToken(absl::string_view token, absl::string_view why) {
  return BadField(absl::InvalidArgumentError(absl::StrCat(
                      "page_token `", QuoteExcerpt(token), "` is ", why,
                      "; a page token is a next_page_token of the same listing, or "
                      "empty for the first page")),
                  "page_token", "BAD_PAGE_TOKEN");
}

// Reads one length-prefixed field of a token's payload at `at`.
bool ReadTokenField(absl::string_view payload, size_t& at, absl::string_view& field) {
  if (at >= payload.size()) return false;
  const size_t length = static_cast<unsigned char>(payload[at]);
  if (payload.size() - at - 1 < length) return false;
  field = payload.substr(at + 1, length);
  at += 1 + length;
  return true;
}

}  // namespace

std::string PageToken(Listing listing, absl::string_view scope,
                      absl::string_view last_id) {
  scope = scope.substr(0, 255);  // ids are shorter (robots: 128 bytes)
  last_id = last_id.substr(0, 255);
  std::string payload;
  payload.push_back(kTokenVersion);
  payload.push_back(static_cast<char>(listing));
  payload.push_back(static_cast<char>(scope.size()));
  absl::StrAppend(&payload, scope);
  payload.push_back(static_cast<char>(last_id.size()));
  absl::StrAppend(&payload, last_id);
  absl::StrAppend(&payload, TokenChecksum(payload));
  return absl::WebSafeBase64Escape(payload);
}

absl::StatusOr<PageRequest> ReadPageRequest(int32_t page_size,
                                            absl::string_view page_token, Listing listing,
                                            absl::string_view scope) {
  if (page_size < 0) {
    return BadField(absl::InvalidArgumentError(
                        absl::StrCat("page_size must not be negative (got ", page_size,
                                     "); 0 asks for the default page")),
                    "page_size", "BAD_PAGE_SIZE");
  }
  PageRequest page;
  if (page_token.empty()) {
    // No page_size and no token: an old client's request, answered as before pages
    // (everything), up to what fits in one message.
    if (page_size > 0)
      page.max_items = static_cast<size_t>(std::min(page_size, kMaxPageSize));
    return page;
  }
  page.max_items = static_cast<size_t>(
      page_size == 0 ? kDefaultPageSize : std::min(page_size, kMaxPageSize));
  if (page_token.size() > kMaxPageTokenBytes) {
    return BadPageToken(page_token, absl::StrCat("too long for a page token (",
                                                 page_token.size(), " bytes)"));
  }
  std::string payload;
  // Only the canonical spelling: no padding, no other alphabet, nothing ignored.
  if (!absl::WebSafeBase64Unescape(page_token, &payload) ||
      absl::WebSafeBase64Escape(payload) != page_token) {
    return BadPageToken(page_token, "not a page token (not unpadded base64url)");
  }
  if (payload.size() < 2 + kChecksumBytes || payload[0] != kTokenVersion) {
    return BadPageToken(page_token, "not a page token of this server's version");
  }
  const absl::string_view body =
      absl::string_view(payload).substr(0, payload.size() - kChecksumBytes);
  if (TokenChecksum(body) != absl::string_view(payload).substr(body.size())) {
    return BadPageToken(page_token, "damaged or truncated (its checksum does not match)");
  }
  size_t at = 2;
  absl::string_view token_scope;
  absl::string_view last_id;
  if (!ReadTokenField(body, at, token_scope) || !ReadTokenField(body, at, last_id) ||
      at != body.size() || last_id.empty()) {
    return BadPageToken(page_token, "malformed");
  }
  const auto token_listing = static_cast<Listing>(body[1]);
  if (token_listing != Listing::kSessions && token_listing != Listing::kRobots) {
    return BadPageToken(page_token, "of no known listing");
  }
  if (token_listing != listing) {
    return BadPageToken(page_token,
                        absl::StrCat("a page token of ", ListingMethod(token_listing),
                                     ", not of ", ListingMethod(listing)));
  }
  if (token_scope != scope) {
    return BadPageToken(page_token, "a page token of another session's robots");
  }
  page.after = std::string(last_id);
  return page;
}

std::vector<std::string> PageOfIds(std::vector<std::string> ids, const PageRequest& page,
                                   bool& more) {
  if (!page.after.empty()) {
    ids.erase(std::remove_if(ids.begin(), ids.end(),
                             [&](const std::string& id) { return id <= page.after; }),
              ids.end());
  }
  more = ids.size() > page.max_items;
  if (more) {
    std::nth_element(ids.begin(), ids.begin() + static_cast<ptrdiff_t>(page.max_items),
                     ids.end());
    ids.resize(page.max_items);
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

PageBudget::PageBudget(uint64_t max_message_bytes)
    : left_(max_message_bytes > kPageTokenReserveBytes
                ? max_message_bytes - kPageTokenReserveBytes
                : 0) {}

bool PageBudget::Take(size_t item_bytes) {
  // The item, the field's tag (one byte: field 1) and the item's length (a varint of
  // 7 bits a byte).
  uint64_t bytes = 1 + item_bytes + 1;
  for (uint64_t n = item_bytes >> 7; n != 0; n >>= 7) ++bytes;
  if (bytes > left_) return false;
  left_ -= bytes;
  return true;
}

absl::Status ItemTooLarge(absl::string_view what, absl::string_view id, size_t bytes,
                          uint64_t max_message_bytes) {
  return rpc::WithReason(
      absl::ResourceExhaustedError(absl::StrCat(
          what, " ", QuoteExcerpt(id), " takes ", bytes,
          " bytes, more than a response of this server may (", max_message_bytes,
          " bytes with room for the page token; --max-message-mb)")),
      "RESPONSE_TOO_LARGE");
}

}  // namespace opportune::server
