// A fixed-size bit set over dense indices (states, choices): 1 bit per element, word-wise
// counting. Not thread-safe for concurrent writes.
#ifndef OPPORTUNE_CORE_UTIL_BITSET_H_
#define OPPORTUNE_CORE_UTIL_BITSET_H_

#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/util/huge_page_allocator.h"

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
  // The bits as 64-bit words, bit i of the set is bit i % 64 of word i / 64.
  size_t num_words() const { return words_.size(); }
  uint64_t word(size_t k) const { return words_[k]; }

  // Set operations with a bit set of the same size; word-wise.
  Bitset& operator&=(const Bitset& other) {
    for (size_t k = 0; k < words_.size(); ++k) words_[k] &= other.words_[k];
    return *this;
  }
  // How many bits are set here and not in `other` (of the same size); word-wise.
  size_t CountNotIn(const Bitset& other) const {
    size_t n = 0;
    for (size_t k = 0; k < words_.size(); ++k) {
      n += static_cast<size_t>(std::popcount(words_[k] & ~other.words_[k]));
    }
    return n;
  }
  // This set's complement (within its size).
  Bitset Complement() const {
    Bitset c(size_, true);
    for (size_t k = 0; k < words_.size(); ++k) c.words_[k] &= ~words_[k];
    return c;
  }

  // Whether any bit in [begin, end) is set; word-wise.
  bool AnyInRange(size_t begin, size_t end) const {
    if (begin >= end) return false;
    const size_t first = begin / 64;
    const size_t last = (end - 1) / 64;
    const uint64_t head = ~uint64_t{0} << (begin % 64);
    const uint64_t tail = ~uint64_t{0} >> (63 - (end - 1) % 64);
    if (first == last) return (words_[first] & head & tail) != 0;
    if ((words_[first] & head) != 0 || (words_[last] & tail) != 0) return true;
    for (size_t k = first + 1; k < last; ++k) {
      if (words_[k] != 0) return true;
    }
    return false;
  }

  // Calls f(i) for every set bit, in increasing order.
  template <typename F>
  void ForEach(F f) const {
    ForEachWord([](uint64_t w, size_t) { return w; }, f);
  }
  // Calls f(i) for every set bit in [begin, end), in increasing order.
  template <typename F>
  void ForEachInRange(size_t begin, size_t end, F f) const {
    if (begin >= end) return;
    auto word = [&](uint64_t w, size_t k) {
      if (k * 64 < begin) w &= ~uint64_t{0} << (begin % 64);
      if ((k + 1) * 64 > end) w &= ~uint64_t{0} >> (64 - end % 64);
      return w;
    };
    ForEachWord(word, f, begin / 64, (end + 63) / 64);
  }
  // Calls f(i) for every bit set here and not in `other` (of the same size).
  template <typename F>
  void ForEachNotIn(const Bitset& other, F f) const {
    ForEachWord([&other](uint64_t w, size_t k) { return w & ~other.words_[k]; }, f);
  }

 private:
  // Calls f(i) for the bits of word(words_[k], k), for the words k in [first, last).
  template <typename Word, typename F>
  void ForEachWord(Word word, F f, size_t first = 0, size_t last = ~size_t{0}) const {
    for (size_t k = first; k < std::min(last, words_.size()); ++k) {
      for (uint64_t bits = word(words_[k], k); bits != 0; bits &= bits - 1) {
        f(k * 64 + static_cast<size_t>(std::countr_zero(bits)));
      }
    }
  }

  size_t size_ = 0;
  HugeVector<uint64_t> words_;
};

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_BITSET_H_
