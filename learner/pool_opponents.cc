#include "learner/pool_opponents.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace luxrl::learner {
namespace {

league::Outcome ToLeague(rollout::GameOutcome outcome) {
  switch (outcome) {
    case rollout::GameOutcome::kWin:
      return league::Outcome::kWin;
    case rollout::GameOutcome::kLoss:
      return league::Outcome::kLoss;
    case rollout::GameOutcome::kDraw:
      break;
  }
  return league::Outcome::kDraw;
}

}  // namespace

PoolOpponentSource::PoolOpponentSource(league::League* league,
                                       league::SamplerConfig sampler,
                                       nn::ModelShape shape,
                                       bool sum_all_components)
    : league_(league),
      sampler_(std::move(sampler)),
      shape_(std::move(shape)),
      sum_all_components_(sum_all_components) {
  // The learner is not a pool entry; its newest snapshot is the paper's
  // "latest self" and must stay eligible.
  sampler_.exclude_requester = false;
}

absl::StatusOr<int64_t> PoolOpponentSource::Sample() {
  if (learner_entry_ < 0) {
    return absl::FailedPreconditionError(
        "no learner snapshot in the pool to sample opponents for");
  }
  ASSIGN_OR_RETURN(league::SampledOpponent sampled,
                   league_->SampleOpponentFor(sampler_, learner_entry_, rng_));
  return sampled.entry.id;
}

absl::StatusOr<rollout::Policy*> PoolOpponentSource::PolicyOf(int64_t id) {
  auto it = loaded_.find(id);
  if (it != loaded_.end()) return it->second.policy.get();
  ASSIGN_OR_RETURN(std::string blob, league_->ReadBlob(id));
  Loaded loaded;
  loaded.net = nn::PolicyNet(shape_);
  RETURN_IF_ERROR(nn::DeserializeWeights(loaded.net, blob));
  loaded.net->eval();
  loaded.policy = std::make_unique<rollout::NetPolicy>(
      loaded.net, sum_all_components_, rollout::NetPolicy::ValueTransform{},
      absl::StrCat("pool:", id));
  rollout::Policy* policy = loaded.policy.get();
  loaded_.emplace(id, std::move(loaded));
  return policy;
}

absl::Status PoolOpponentSource::Report(
    const std::vector<rollout::GameResult>& results) {
  std::vector<league::Report> reports;
  for (const rollout::GameResult& r : results) {
    if (r.opponent < 0 || r.opponent == learner_entry_) continue;
    reports.push_back({learner_entry_, r.opponent, ToLeague(r.outcome)});
  }
  if (reports.empty()) return absl::OkStatus();
  return league_->ReportResults(reports).status();
}

void PoolOpponentSource::Retain(const std::vector<int64_t>& in_use) {
  for (auto it = loaded_.begin(); it != loaded_.end();) {
    const bool playing =
        std::find(in_use.begin(), in_use.end(), it->first) != in_use.end();
    it = playing || league_->Get(it->first).ok() ? std::next(it)
                                                 : loaded_.erase(it);
  }
}

}  // namespace luxrl::learner
