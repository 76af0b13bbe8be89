// A software prefetch that the compiler keeps. GCC 12 (Debian 12's) deletes
// __builtin_prefetch calls in our search and sweep loops as dead code (its tree-level
// dead-code elimination takes the hint for removable; -fno-tree-dce keeps them): for a
// while every prefetch of the product sweep and of the reachability searches had
// silently gone, and only the object code showed it. A volatile asm is never deleted.
#ifndef OPPORTUNE_CORE_UTIL_PREFETCH_H_
#define OPPORTUNE_CORE_UTIL_PREFETCH_H_

namespace opportune {

// Hints that the cache line holding p will be read soon. Any address will do (one past
// an array's end, null): a prefetch never faults, and the address goes to the asm as a
// register, so nothing is dereferenced in C++ either.
inline void PrefetchForRead(const void* p) {
#if defined(__x86_64__) || defined(__i386__)
  asm volatile("prefetcht0 (%0)" : : "r"(p));
#else
  __builtin_prefetch(p);
#endif
}

}  // namespace opportune

#endif  // OPPORTUNE_CORE_UTIL_PREFETCH_H_
