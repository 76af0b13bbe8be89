// A fixed-size bit set over dense indices (states, choices): 1 bit per element, word-wise
// counting. Not thread-safe for concurrent writes.
#ifndef OPPORTUNE_CORE_UTIL_BITSET_H_
#define OPPORTUNE_CORE_UTIL_BITSET_H_

#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace opportune {

class Bitset {
 public:
  Bitset() = default;
  explicit Bitset(size_t size, bool value = false)
      : size_(size), words_((size + 63) / 64, value ? ~uint64_t{0} : 0) {
    if (value && size % 64 != 0) words_.back() &= (uint64_t{1} << (size % 64)) - 1;
  }
  size_t size() const { return size_; }
  bool Test(size_t i) const { return ((words_[i / 64] >> (i % 64)) & 1) != 0; }
  void Set(size_t i) { words_[i / 64] |= uint64_t{1} << (i % 64); }
  void Reset(size_t i) { words_[i / 64] &= ~(uint64_t{1} << (i % 64)); }
  size_t Count() const {
    size_t n = 0;
    for (uint64_t w : words_) n += static_cast<size_t>(std::popcount(w));
    return n;
  }
  bool operator==(const Bitset&) const = default;

 private:
  size_t size_ = 0;
  std::vector<uint64_t> words_;
};

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_BITSET_H_
