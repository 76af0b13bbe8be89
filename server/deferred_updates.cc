#include "server/deferred_updates.h"

#include <utility>

namespace opportune::server {
namespace {

struct Group {
  const SessionStore* store;
  std::vector<DeferredUpdate> updates;
};

// The write group this thread is collecting, if any.
thread_local Group* current_group = nullptr;

}  // namespace

std::vector<DeferredUpdate> CollectUpdates(const SessionStore* store,
                                           const std::function<void()>& writes) {
  Group group{store, {}};
  Group* const outer = current_group;
  current_group = &group;
  writes();
  current_group = outer;
  return std::move(group.updates);
}

bool DeferUpdate(const SessionStore* store, const StoredRobot& robot,
                 uint64_t expected_seq) {
  if (current_group == nullptr || current_group->store != store) return false;
  current_group->updates.push_back({robot, expected_seq});
  return true;
}

}  // namespace opportune::server
