// Pages of ListSessions and ListRobots (the Google API design guide's AIP-158): the
// page a request asks for, its page token read as the hostile input it may be, and
// how many items fit in one response within the server's message limit.
//
// A page token is opaque to clients; it says what it continues and where: the
// base64url (no padding) of
//   version (1 byte, 1) | listing (1 byte: Listing) | scope length (1 byte) | scope |
//   last id length (1 byte) | last id | the first 4 bytes of the SHA-256 of all before
// where the scope is what is listed (the session id for robots, empty for sessions)
// and the last id the id the previous page ended with: the next page lists the ids
// greater than it, so items that exist throughout are listed exactly once whatever is
// added or deleted between pages. Tokens do not expire and do not depend on the
// tenant or the replica (the caller's own sessions and robots are what is listed).
#ifndef OPPORTUNE_SERVER_LIST_PAGES_H_
#define OPPORTUNE_SERVER_LIST_PAGES_H_

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace opportune::server {

// page_size 0 with a page token; page_size above the maximum is taken as it.
inline constexpr int32_t kDefaultPageSize = 100;
inline constexpr int32_t kMaxPageSize = 1000;
// Room kept in every response for its next_page_token (tokens are far shorter).
inline constexpr size_t kPageTokenReserveBytes = 1024;
// Longer page_token values are refused before they are decoded.
inline constexpr size_t kMaxPageTokenBytes = 512;

// What a token lists: a token of one listing is refused by every other.
enum class Listing : uint8_t { kSessions = 1, kRobots = 2 };

// One request's page, checked.
struct PageRequest {
  // The page holds ids greater than this ("": from the first), in order.
  std::string after;
  // At most this many items. An old client's request (no page_size, no token) has no
  // count limit: everything that fits in one message, as before lists had pages.
  size_t max_items = std::numeric_limits<size_t>::max();
};

// The page of a request: INVALID_ARGUMENT with BAD_PAGE_SIZE on page_size when it is
// negative, with BAD_PAGE_TOKEN on page_token when the token is not one this server
// made for `listing` of `scope`.
absl::StatusOr<PageRequest> ReadPageRequest(int32_t page_size,
                                            absl::string_view page_token, Listing listing,
                                            absl::string_view scope);

// The token of the page after `last_id` (at most 255 bytes each of scope and id).
std::string PageToken(Listing listing, absl::string_view scope,
                      absl::string_view last_id);

// The ids of `ids` (any order, no duplicates) greater than page.after, sorted, at
// most page.max_items of them; `more` tells whether greater ones were left out.
// Linear in ids.size() plus the sort of the page.
std::vector<std::string> PageOfIds(std::vector<std::string> ids, const PageRequest& page,
                                   bool& more);

// The bytes of one response: items are taken while the response, with room for its
// next_page_token, stays within the server's message limit.
class PageBudget {
 public:
  explicit PageBudget(uint64_t max_message_bytes);

  // Counts an item of the response's repeated field (its serialized size, without
  // the field's tag and length) and returns true if it fits; false leaves the count.
  bool Take(size_t item_bytes);

 private:
  uint64_t left_;
};

// RESOURCE_EXHAUSTED (RESPONSE_TOO_LARGE): one item alone is larger than a response
// may be, so no page can hold it.
absl::Status ItemTooLarge(absl::string_view what, absl::string_view id, size_t bytes,
                          uint64_t max_message_bytes);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_LIST_PAGES_H_
