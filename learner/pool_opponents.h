// train_local's opponents: snapshots of the learner in an in-process league
// pool (league/league.h), drawn by the run's sampler mixture for every new
// game, with finished games reported to the pool (TrueSkill and payoff) as
// "the learner's newest snapshot vs the opponent". Opponent networks are
// loaded when drawn (an entry may be evicted before its game ends) and kept
// while a game plays them or the pool still holds them.
//
// Ownership: the League must outlive the source. Thread-safety: one thread.
#ifndef LUXRL_LEARNER_POOL_OPPONENTS_H_
#define LUXRL_LEARNER_POOL_OPPONENTS_H_

#include <cstdint>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "common/nn/model_shape.h"
#include "common/rollout/opponents.h"
#include "league/league.h"
#include "league/sampling.h"

namespace luxrl::learner {

class PoolOpponentSource final : public rollout::OpponentSource {
 public:
  PoolOpponentSource(league::League* league, league::SamplerConfig sampler,
                     nn::ModelShape shape, bool sum_all_components);

  // Draws from now on with a generator seeded by `seed`.
  void Seed(uint64_t seed) { rng_.seed(seed); }
  // The entry that stands for the learner: the requester of draws and side
  // a of reports (games against itself are not rated).
  void set_learner_entry(int64_t id) { learner_entry_ = id; }
  int64_t learner_entry() const { return learner_entry_; }

  absl::StatusOr<int64_t> Sample() override;
  absl::StatusOr<rollout::Policy*> PolicyOf(int64_t id) override;
  // Rejections (e.g. a rating gap the library refuses) are counted by the
  // league; only an IO error is returned.
  absl::Status Report(const std::vector<rollout::GameResult>& results) override;
  void Retain(const std::vector<int64_t>& in_use) override;

  size_t loaded() const { return loaded_.size(); }

 private:
  struct Loaded {
    nn::PolicyNet net{nullptr};
    std::unique_ptr<rollout::NetPolicy> policy;
  };
  league::League* league_;
  league::SamplerConfig sampler_;
  nn::ModelShape shape_;
  bool sum_all_components_;
  std::mt19937_64 rng_;
  int64_t learner_entry_ = -1;
  std::map<int64_t, Loaded> loaded_;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_POOL_OPPONENTS_H_
