// Collapses concurrent identical computations: the first caller for a key computes,
// callers that arrive with the same key while it runs wait for its result instead of
// repeating the work (two fleet managers creating the same session at once solve it
// once). A waiter polls its own stop function, so its deadline and cancellation still
// apply; a waiter whose leader failed computes itself, because the failure may be the
// leader's own (its deadline, its limits) rather than the input's.
#ifndef OPPORTUNE_SERVER_SINGLE_FLIGHT_H_
#define OPPORTUNE_SERVER_SINGLE_FLIGHT_H_

#include <functional>
#include <memory>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"

namespace opportune::server {

template <typename T>
class SingleFlight {
 public:
  // The result of `compute`, run here or by a concurrent caller with the same key
  // (then `*shared` is set). Non-OK from `stop` while waiting ends the wait with it.
  absl::StatusOr<T> Do(const std::string& key,
                       const std::function<absl::StatusOr<T>()>& compute,
                       const std::function<absl::Status()>& stop, bool* shared) {
    *shared = false;
    while (true) {
      std::shared_ptr<Call> call;
      bool leader = false;
      {
        absl::MutexLock lock(&mu_);
        std::shared_ptr<Call>& slot = calls_[key];
        if (slot == nullptr) {
          slot = std::make_shared<Call>();
          leader = true;
        } else {
          ++slot->waiters;
        }
        call = slot;
      }
      if (leader) {
        absl::StatusOr<T> result = compute();
        {
          absl::MutexLock lock(&mu_);
          calls_.erase(key);
        }
        absl::MutexLock lock(&call->mu);
        call->result = result;
        call->done = true;
        return result;
      }
      absl::MutexLock lock(&call->mu);
      while (!call->mu.AwaitWithTimeout(absl::Condition(&call->done),
                                        absl::Milliseconds(20))) {
        if (absl::Status s = stop(); !s.ok()) return s;
      }
      if (call->result.ok()) {
        *shared = true;
        return call->result;
      }
      // The leader failed: try again, as a leader if nobody else is computing now.
    }
  }

  // Keys being computed now, and callers that joined the computation of `key` (for
  // tests and status).
  size_t in_flight() const {
    absl::MutexLock lock(&mu_);
    return calls_.size();
  }
  int waiters(const std::string& key) const {
    absl::MutexLock lock(&mu_);
    auto it = calls_.find(key);
    return it == calls_.end() ? 0 : it->second->waiters;
  }

 private:
  struct Call {
    absl::Mutex mu;
    bool done ABSL_GUARDED_BY(mu) = false;
    absl::StatusOr<T> result ABSL_GUARDED_BY(mu) = absl::UnknownError("not computed");
    int waiters = 0;  // guarded by the flight's mu_
  };
  mutable absl::Mutex mu_;
  absl::flat_hash_map<std::string, std::shared_ptr<Call>> calls_ ABSL_GUARDED_BY(mu_);
};

}  // namespace opportune::server

#endif  // OPPORTUNE_SERVER_SINGLE_FLIGHT_H_
