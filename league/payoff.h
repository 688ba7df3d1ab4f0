// Payoff table of the league: for every ordered pair of player ids (a, b) the
// decayed counts of a's wins, draws and losses against b, and a's win rate
// against b, the input of PFSP opponent sampling (league/sampling.h).
//
// Decay: each update of a pair first multiplies that pair's counts by
// `decay` (0.99 by default, as in the issue), then adds 1 to the reported
// outcome, so recent games weigh more. Counts of other pairs are untouched.
// The two orientations are one record: a win of a over b is a loss of b
// against a, so Counts(a, b) and Counts(b, a) always mirror each other.
//
// A player id identifies one rated pool entry (a checkpoint or an anchor);
// the table knows nothing else about it. Self pairs (a == b) are never
// stored: updating one is an error and WinRate(a, a) is 0.5.
//
// Thread-safety: not thread-safe. The server calls it from one thread at a
// time and callers hold a lock around every call (const calls may run
// concurrently with each other, never with a mutating call).
#ifndef LUXRL_LEAGUE_PAYOFF_H_
#define LUXRL_LEAGUE_PAYOFF_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace luxrl::league {

// The result of one game from the first player's point of view.
enum class Outcome { kWin, kDraw, kLoss };

// "win", "draw", "loss".
std::string_view OutcomeName(Outcome outcome);
// Parses "win", "draw" or "loss" (exact, lower case); InvalidArgument
// naming the accepted spellings otherwise.
absl::StatusOr<Outcome> ParseOutcome(std::string_view name);
// kWin <-> kLoss; kDraw stays.
Outcome Reverse(Outcome outcome);

// Decayed counts of one ordered pair, from the first player's point of view.
struct PayoffCounts {
  double wins = 0;
  double draws = 0;
  double losses = 0;

  double games() const { return wins + draws + losses; }
  // The same counts from the other player's point of view.
  PayoffCounts Mirrored() const { return {losses, draws, wins}; }
};

// One stored pair in a snapshot: counts of `a` against `b`.
struct PayoffRow {
  int64_t a = 0;
  int64_t b = 0;
  double wins = 0;
  double draws = 0;
  double losses = 0;
};

// Plain copy of a table for durability (the server serializes it however it
// likes). Snapshot() writes each pair once, as a < b, sorted by (a, b).
struct PayoffSnapshot {
  double decay = 0.99;
  std::vector<PayoffRow> rows;
};

class PayoffTable {
 public:
  static constexpr double kDefaultDecay = 0.99;

  // An empty table with the default decay.
  PayoffTable() = default;

  // An empty table; InvalidArgument unless 0 < decay <= 1 (1 = no decay).
  static absl::StatusOr<PayoffTable> Create(double decay);

  // Rebuilds a table from a snapshot. Rows may come in either orientation
  // (a row (b, a) is stored mirrored). InvalidArgument, naming the row, for:
  // a bad decay, a self pair, a count that is negative, NaN or infinite, or
  // the same unordered pair twice.
  static absl::StatusOr<PayoffTable> FromSnapshot(
      const PayoffSnapshot& snapshot);

  PayoffSnapshot Snapshot() const;

  // Records one game of `a` against `b` with `outcome` for a: decays the
  // pair's counts, then adds 1 to the outcome (and its mirror for (b, a)).
  // InvalidArgument if a == b (the table is unchanged).
  absl::Status Update(int64_t a, int64_t b, Outcome outcome);

  // Decayed counts of a against b; all zero for an unplayed pair.
  PayoffCounts Counts(int64_t a, int64_t b) const;
  // Decayed number of games of the pair (the same for (a, b) and (b, a)).
  double Games(int64_t a, int64_t b) const { return Counts(a, b).games(); }
  // (wins + draws / 2) / games of a against b, in [0, 1]; 0.5 when the pair
  // has no games (also for a == b).
  double WinRate(int64_t a, int64_t b) const;

  // Drops every pair that involves `id` (both orientations). Returns the
  // number of pairs dropped.
  size_t Remove(int64_t id);

  // Number of stored unordered pairs.
  size_t num_pairs() const { return pairs_.size(); }
  double decay() const { return decay_; }

 private:
  explicit PayoffTable(double decay) : decay_(decay) {}

  double decay_ = kDefaultDecay;
  // Keyed by (low id, high id); counts from the low id's point of view.
  std::map<std::pair<int64_t, int64_t>, PayoffCounts> pairs_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_PAYOFF_H_
