// The robot updates of a write group (SessionStore::WriteGroup), kept until the group
// ends by stores that commit a group at once (SQLite: one transaction; Redis: one
// script). Kept per thread: a group is its caller's writes, and other threads' calls
// meanwhile are written as they come.
#ifndef OPPORTUNE_SERVER_DEFERRED_UPDATES_H_
#define OPPORTUNE_SERVER_DEFERRED_UPDATES_H_

#include <cstdint>
#include <functional>
#include <vector>

#include "server/session_store.h"

namespace opportune::server {

struct DeferredUpdate {
  StoredRobot robot;
  uint64_t expected_seq;
};

// Runs `writes` and returns the robot updates this thread made to `store` meanwhile
// (each kept by Defer instead of written), in order.
std::vector<DeferredUpdate> CollectUpdates(const SessionStore* store,
                                           const std::function<void()>& writes);

// Inside CollectUpdates for `store` on this thread: keeps the update and returns true
// (the store writes it when the group ends). Otherwise false: write it now.
bool DeferUpdate(const SessionStore* store, const StoredRobot& robot,
                 uint64_t expected_seq);

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_DEFERRED_UPDATES_H_
