// The league's plain record types, shared by the pool (league/league.h), the
// service and the client (league/client.h) without pulling in either: what a
// client says about a checkpoint, a pool entry, and one game report.
#ifndef LUXRL_LEAGUE_RECORDS_H_
#define LUXRL_LEAGUE_RECORDS_H_

#include <cstdint>
#include <string>

#include "league/payoff.h"
#include "league/trueskill.h"

namespace luxrl::league {

// The default ZeroMQ endpoint of league_server, its clients and league_ctl
// (the run config's league.endpoint defaults to the same, pinned by a test).
inline constexpr char kDefaultLeagueEndpoint[] = "tcp://127.0.0.1:5557";

// What a client says about a checkpoint when registering it. Strings are
// printable ASCII (0x20..0x7e); player_id 1..256 bytes, config_hash 0..256
// (league/validation.h checks this).
struct CheckpointInfo {
  std::string player_id;       // the agent that produced it, e.g. "main"
  int64_t policy_version = 0;  // >= 0
  int64_t env_steps = 0;       // >= 0
  std::string config_hash;     // of the training config (opaque)
};

// One pool entry (a checkpoint or an anchor).
struct Entry {
  int64_t id = 0;  // assigned, increasing, never reused
  std::string player_id;
  int64_t policy_version = 0;
  int64_t env_steps = 0;
  std::string config_hash;
  std::string blob_sha256;    // 64 lower-case hex digits
  int64_t blob_size = 0;      // bytes
  int64_t created_order = 0;  // registration order (the id at creation)
  Rating rating;
  int64_t games = 0;  // accepted reports that involved the entry
  bool anchor = false;

  bool operator==(const Entry& other) const;
  bool operator!=(const Entry& other) const { return !(*this == other); }
};

// One game between two entries; `outcome` is from a's point of view.
struct Report {
  int64_t a = 0;
  int64_t b = 0;
  Outcome outcome = Outcome::kWin;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_RECORDS_H_
