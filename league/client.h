// A client of league_server: typed calls over one DEALER connection, each
// with a timeout (a missing server is DeadlineExceeded, never a hang). A
// reply with `error` set becomes that absl::Status; a reply that does not
// parse, has another request_id or version, or lacks the expected body is
// Internal (the connection is then replaced, see net::DealerClient).
//
// Thread-safety: one thread at a time per client; use one client per thread.
#ifndef LUXRL_LEAGUE_CLIENT_H_
#define LUXRL_LEAGUE_CLIENT_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/net/zmq_util.h"
#include "league/records.h"
#include "league/trueskill.h"
#include "proto/league.pb.h"

namespace luxrl::league {

struct ClientOptions {
  std::string endpoint = kDefaultLeagueEndpoint;
  int timeout_ms = 5000;  // per request (per chunk for GetCheckpoint)
  int64_t max_reply_bytes = int64_t{1} << 30;
  std::shared_ptr<const net::CurveKeys> curve;  // the run's keys, or null
  // Sent with every request ("actor-3", "learner"): the league shows when
  // it last heard from each client (league_ctl stats). "" = anonymous.
  std::string client_name;
};

class LeagueClient {
 public:
  // `context` must outlive the client. InvalidArgument for bad options.
  static absl::StatusOr<std::unique_ptr<LeagueClient>> Connect(
      zmq::context_t& context, const ClientOptions& options);

  // Sends `request` with version and a fresh request_id filled in and
  // returns the reply (error replies become their status).
  absl::StatusOr<proto::LeagueReply> Call(proto::LeagueRequest request);

  // --- Typed calls. ---
  absl::StatusOr<proto::EntryMsg> Register(
      const CheckpointInfo& info, std::string_view blob,
      std::optional<Rating> initial_rating = std::nullopt);
  absl::StatusOr<proto::EntryMsg> AddAnchor(const CheckpointInfo& info,
                                            std::string_view blob,
                                            const Rating& rating);
  absl::StatusOr<std::vector<proto::SampledEntryMsg>> Sample(
      const proto::SampleOpponentRequest& request);
  // One status per report (OK = accepted).
  absl::StatusOr<std::vector<absl::Status>> Report(
      const std::vector<league::Report>& reports);
  // The whole blob, fetched in chunks of at most chunk_bytes (0 = the
  // server's limit), checked against the entry's size and SHA-256 (DataLoss
  // otherwise). `entry` receives the entry if not null.
  absl::StatusOr<std::string> GetCheckpoint(int64_t id,
                                            proto::EntryMsg* entry = nullptr,
                                            int64_t chunk_bytes = 0);
  absl::StatusOr<std::vector<proto::EntryMsg>> ListPool();
  absl::StatusOr<std::vector<proto::LeaderboardRow>> Leaderboard(
      int32_t limit = 0);
  // brief: without the per-client "seconds since" counters.
  absl::StatusOr<proto::StatsReply> Stats(bool brief = false);

  const ClientOptions& options() const { return options_; }

 private:
  LeagueClient(ClientOptions options, std::unique_ptr<net::DealerClient> dealer)
      : options_(std::move(options)), dealer_(std::move(dealer)) {}

  ClientOptions options_;
  std::unique_ptr<net::DealerClient> dealer_;
  uint64_t next_request_id_ = 1;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_CLIENT_H_
