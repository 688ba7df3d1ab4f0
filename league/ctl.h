// league_ctl: the command-line client of league_server, as a library function
// so that tests can run it in-process, many times, without global flag state.
//
//   league_ctl [--endpoint E] [--timeout_ms N] COMMAND [ARGS...]
//
// Commands (LeagueCtlUsage() has the full text):
//   pool          every entry as a table
//   leaderboard   entries by expose, with the win rate vs the newest entry
//   sample        draws opponents with the server's sampler
//   report        reports one game
//   get           downloads a checkpoint blob to a file (atomically)
//   stats         pool size, uptime and every counter
//   register      registers a checkpoint (or an anchor) from a file
//   rate          local TrueSkill calculator (no server): Rate1vs1
//   help          the usage text
//
// Options take their value as the next argument or after '='
// (`--limit 5`, `--limit=5`). The default endpoint is tcp://127.0.0.1:5557,
// or the environment variable LUXRL_LEAGUE_ENDPOINT when it is set and not
// empty. Every request is bounded by --timeout_ms (a missing server is an
// error after that long, never a hang).
//
// Exit codes: 0 success; 1 a request failed (the server's error, no server,
// an IO error, a Rate1vs1 error), printed to `err` as "error: MESSAGE";
// 2 a usage error (unknown command or option, a missing or malformed
// argument), printed to `err` followed by the usage text.
//
// Thread-safety: RunLeagueCtl keeps no state between calls; concurrent calls
// are fine (zmq::context_t is thread-safe) as long as the streams differ.
#ifndef LUXRL_LEAGUE_CTL_H_
#define LUXRL_LEAGUE_CTL_H_

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "league/records.h"
#include "zmq.hpp"

namespace luxrl::league {

inline constexpr const char* kLeagueCtlDefaultEndpoint = kDefaultLeagueEndpoint;
inline constexpr int kLeagueCtlDefaultTimeoutMs = 3000;
// register reads at most this many blob bytes unless --max_blob_bytes says
// otherwise: the most a league accepts by default
// (league::OpenOptions::max_blob_bytes, pinned by a test).
inline constexpr int64_t kLeagueCtlDefaultMaxBlobBytes = int64_t{1} << 30;

// Runs one league_ctl command. `args` excludes argv[0]. Writes results to
// `out` and diagnostics to `err`; returns the exit code (see above).
// `context` is used for the connection to the server and must outlive the
// call.
int RunLeagueCtl(const std::vector<std::string>& args, std::ostream& out,
                 std::ostream& err, zmq::context_t& context);

// The usage text (commands and options), ending with a newline.
std::string LeagueCtlUsage();

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_CTL_H_
