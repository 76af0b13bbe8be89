// Which thread of the reachability sweep owns which model states (a phase of
// BuildProduct, see core/planning/product.h): contiguous ranges of whole 64-state
// words, with about equal numbers of model transitions. Only a pair's owner adds it,
// so no bit or word of the sweep's sets is written by two threads.
#ifndef OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STATE_OWNERS_H_
#define OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STATE_OWNERS_H_

#include <cstddef>
#include <vector>

#include "core/mdp/mdp.h"

namespace opportune::planning::product_build {

class StateOwners {
 public:
  // At most `threads` owners, and at most one per 64 model states.
  StateOwners(const mdp::Mdp& model, int threads);

  size_t count() const { return begin_.size() - 1; }
  mdp::StateIndex begin(size_t owner) const { return begin_[owner]; }
  mdp::StateIndex end(size_t owner) const { return begin_[owner + 1]; }
  // Owners are few (one per thread): a scan beats a binary search.
  size_t Of(mdp::StateIndex s) const {
    size_t i = 0;
    while (s >= begin_[i + 1]) ++i;
    return i;
  }

 private:
  std::vector<mdp::StateIndex> begin_;  // per owner, and one past the last state
};

}  // namespace opportune::planning::product_build

#endif  // OPPORTUNE_CORE_PLANNING_PRODUCT_BUILD_STATE_OWNERS_H_
