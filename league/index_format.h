// The league's index.json (layout in league/FORMAT.md): the state it holds,
// its writer and its validating reader. The writer emits one line of compact
// JSON with sorted keys and the body's CRC-32; doubles round-trip bit for
// bit. The reader checks syntax, checksum, format and version, every field's
// type and range and the references between entries and payoff rows (not
// the blob files); any failure is DataLoss naming the field
// (FailedPrecondition for a newer version), never a crash. Pure functions,
// thread-safe.
#ifndef LUXRL_LEAGUE_INDEX_FORMAT_H_
#define LUXRL_LEAGUE_INDEX_FORMAT_H_

#include <cstdint>
#include <map>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/league_config.h"
#include "league/payoff.h"
#include "league/records.h"

namespace luxrl::league {

inline constexpr char kIndexFileName[] = "index.json";
// The version written; versions 1 (no journal) and 2 (a journal created by
// the first report of its generation) are still read. Version 3: the
// journal of the index's generation exists whenever index.json names it.
inline constexpr int64_t kIndexFormatVersion = 3;

struct LeagueCounters {
  int64_t registered = 0;      // checkpoints added by Register
  int64_t anchors_added = 0;   // entries added by AddAnchor
  int64_t removed = 0;         // entries dropped by Remove
  int64_t evicted = 0;         // entries dropped by the pool limit
  int64_t games_reported = 0;  // accepted reports
  // The two below change without a mutation of their own; they are stored
  // with the next acknowledged mutation (so a restart may lose the latest).
  int64_t reports_rejected = 0;   // reports that got an error status
  int64_t requests_rejected = 0;  // counted by the caller (CountRejected...)

  bool operator==(const LeagueCounters& other) const;
};

// Everything an index stores besides config and generation.
struct LeagueState {
  std::map<int64_t, Entry> entries;  // by id
  PayoffTable payoff;
  LeagueCounters counters;
  int64_t next_id = 0;
};

// What ParseIndex() read.
struct LoadedIndex {
  LeagueConfig config;
  LeagueState state;
  int64_t generation = 0;  // journal_generation (0 for version 1)
  int64_t version = 0;     // 1, 2 or 3
};

// The index text of `state` stamped with journal generation `generation`.
std::string SerializeIndex(const LeagueConfig& config, const LeagueState& state,
                           int64_t generation);

// Parses and validates index.json's text (see the top of this file).
absl::StatusOr<LoadedIndex> ParseIndex(const std::string& text);

// DataLoss "index.json: <where>: <what>", the reader's error form (callers
// use it for inconsistencies found outside the text, e.g. blob sizes).
absl::Status IndexCorruptError(std::string_view where, std::string_view what);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_INDEX_FORMAT_H_
