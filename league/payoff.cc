#include "league/payoff.h"

#include <cmath>
#include <cstdint>
#include <string_view>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"

namespace luxrl::league {
namespace {

absl::Status ValidateDecay(double decay) {
  if (!(std::isfinite(decay) && decay > 0.0 && decay <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("payoff decay must be in (0, 1], got ", decay));
  }
  return absl::OkStatus();
}

absl::Status ValidateCount(double value, const char* what, size_t row) {
  if (!(std::isfinite(value) && value >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("payoff snapshot row ", row, ": ", what,
                     " must be finite and >= 0, got ", value));
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view OutcomeName(Outcome outcome) {
  switch (outcome) {
    case Outcome::kWin:
      return "win";
    case Outcome::kDraw:
      return "draw";
    case Outcome::kLoss:
      return "loss";
  }
  return "unknown";
}

absl::StatusOr<Outcome> ParseOutcome(std::string_view name) {
  if (name == "win") return Outcome::kWin;
  if (name == "draw") return Outcome::kDraw;
  if (name == "loss") return Outcome::kLoss;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown outcome \"", absl::string_view(name.data(), name.size()),
      "\"; expected one of: win, draw, loss"));
}

Outcome Reverse(Outcome outcome) {
  switch (outcome) {
    case Outcome::kWin:
      return Outcome::kLoss;
    case Outcome::kLoss:
      return Outcome::kWin;
    case Outcome::kDraw:
      return Outcome::kDraw;
  }
  return outcome;
}

absl::StatusOr<PayoffTable> PayoffTable::Create(double decay) {
  if (absl::Status s = ValidateDecay(decay); !s.ok()) return s;
  return PayoffTable(decay);
}

absl::StatusOr<PayoffTable> PayoffTable::FromSnapshot(
    const PayoffSnapshot& snapshot) {
  if (absl::Status s = ValidateDecay(snapshot.decay); !s.ok()) return s;
  PayoffTable table(snapshot.decay);
  for (size_t i = 0; i < snapshot.rows.size(); ++i) {
    const PayoffRow& row = snapshot.rows[i];
    if (row.a == row.b) {
      return absl::InvalidArgumentError(absl::StrCat(
          "payoff snapshot row ", i, ": self pair (", row.a, ", ", row.b, ")"));
    }
    for (const auto& [value, what] :
         {std::pair{row.wins, "wins"}, std::pair{row.draws, "draws"},
          std::pair{row.losses, "losses"}}) {
      if (absl::Status s = ValidateCount(value, what, i); !s.ok()) return s;
    }
    PayoffCounts counts{row.wins, row.draws, row.losses};
    std::pair<int64_t, int64_t> key{row.a, row.b};
    if (row.a > row.b) {
      key = {row.b, row.a};
      counts = counts.Mirrored();
    }
    if (!table.pairs_.emplace(key, counts).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("payoff snapshot row ", i, ": pair (", row.a, ", ",
                       row.b, ") appears more than once"));
    }
  }
  return table;
}

PayoffSnapshot PayoffTable::Snapshot() const {
  PayoffSnapshot snapshot;
  snapshot.decay = decay_;
  snapshot.rows.reserve(pairs_.size());
  for (const auto& [key, counts] : pairs_) {
    snapshot.rows.push_back(
        {key.first, key.second, counts.wins, counts.draws, counts.losses});
  }
  return snapshot;
}

absl::Status PayoffTable::Update(int64_t a, int64_t b, Outcome outcome) {
  if (a == b) {
    return absl::InvalidArgumentError(
        absl::StrCat("payoff update of player ", a, " against itself"));
  }
  if (a > b) {
    std::swap(a, b);
    outcome = Reverse(outcome);
  }
  PayoffCounts& counts = pairs_[{a, b}];
  counts.wins *= decay_;
  counts.draws *= decay_;
  counts.losses *= decay_;
  switch (outcome) {
    case Outcome::kWin:
      counts.wins += 1.0;
      break;
    case Outcome::kDraw:
      counts.draws += 1.0;
      break;
    case Outcome::kLoss:
      counts.losses += 1.0;
      break;
  }
  return absl::OkStatus();
}

PayoffCounts PayoffTable::Counts(int64_t a, int64_t b) const {
  if (a == b) return {};
  const bool mirrored = a > b;
  auto it = pairs_.find(mirrored ? std::pair{b, a} : std::pair{a, b});
  if (it == pairs_.end()) return {};
  return mirrored ? it->second.Mirrored() : it->second;
}

double PayoffTable::WinRate(int64_t a, int64_t b) const {
  const PayoffCounts counts = Counts(a, b);
  const double games = counts.games();
  if (!(games > 0.0)) return 0.5;
  const double rate = (counts.wins + 0.5 * counts.draws) / games;
  // Guards rounding only; the counts are non-negative.
  return rate < 0.0 ? 0.0 : (rate > 1.0 ? 1.0 : rate);
}

size_t PayoffTable::Remove(int64_t id) {
  size_t removed = 0;
  for (auto it = pairs_.begin(); it != pairs_.end();) {
    if (it->first.first == id || it->first.second == id) {
      it = pairs_.erase(it);
      ++removed;
    } else {
      ++it;
    }
  }
  return removed;
}

}  // namespace luxrl::league
