// Test helper: data-parallel ranks as threads of the test process.
#ifndef LUXRL_LEARNER_TESTING_ON_RANKS_H_
#define LUXRL_LEARNER_TESTING_ON_RANKS_H_

#include <functional>
#include <future>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "learner/collectives.h"

namespace luxrl::learner::testing {

// Runs body(rank, collectives) on `world` ranks, each on its own thread,
// joined on a free loopback port; returns each rank's result (its Connect
// error when it could not join), by rank.
template <typename T>
std::vector<absl::StatusOr<T>> OnRanks(
    int world,
    const std::function<absl::StatusOr<T>(int, Collectives&)>& body) {
  std::promise<int> port;
  std::shared_future<int> bound = port.get_future().share();
  bool told = false;  // rank 0's thread only
  auto rank = [&](int r) -> absl::StatusOr<T> {
    config::Rendezvous rv;
    rv.rank = r;
    rv.world_size = world;
    rv.master_port = r == 0 ? 0 : bound.get();
    absl::StatusOr<std::unique_ptr<Collectives>> c = Collectives::Connect(
        rv, 20000, [&](int p) {
          told = true;
          port.set_value(p);
        });
    if (!c.ok()) {
      if (r == 0 && !told) port.set_value(1);  // no store: a port nobody serves
      return c.status();
    }
    return body(r, **c);
  };
  std::vector<std::future<absl::StatusOr<T>>> running;
  for (int r = 0; r < world; ++r) {
    running.push_back(std::async(std::launch::async, rank, r));
  }
  std::vector<absl::StatusOr<T>> results;
  for (auto& f : running) results.push_back(f.get());
  return results;
}

}  // namespace luxrl::learner::testing

#endif  // LUXRL_LEARNER_TESTING_ON_RANKS_H_
