// A token of a model file read as a number: all of it, or it is not a number.
#ifndef OPPORTUNE_CORE_MDP_NUMBER_TOKEN_H_
#define OPPORTUNE_CORE_MDP_NUMBER_TOKEN_H_

#include <charconv>
#include <system_error>

#include "absl/strings/string_view.h"

namespace opportune::mdp {

// Parses the whole of `token` into `out` (std::from_chars: no spaces, no '+', no
// overflow: out of T's range is false). Empty tokens are not numbers.
template <typename T>
bool ParseNumberToken(absl::string_view token, T& out) {
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), out);
  return ec == std::errc() && end == token.data() + token.size() && !token.empty();
}

}  // namespace opportune::mdp

#endif  // OPPORTUNE_CORE_MDP_NUMBER_TOKEN_H_
