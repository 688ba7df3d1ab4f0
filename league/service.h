// The league's request handler: turns serialized luxrl.proto.LeagueRequest
// messages into serialized LeagueReply messages against one League. No
// transport here (league/server.h puts it behind a ZeroMQ ROUTER), so tests
// and in-process users can drive it directly.
//
// Validation: every request is checked before it touches the league: size
// (max_request_bytes), protobuf syntax, protocol version, a body, and every
// field's range (ids, counts, offsets, ratings, strings; see the .cc). A bad
// request gets a reply with `error` set (an absl::StatusCode number and a
// message) and is counted, by reason, in the service's counters and in the
// league's requests_rejected. Nothing a client sends can crash the service.
//
// Group commit: HandleBatch() applies runs of consecutive ReportResult
// requests with one League::ReportResults call, i.e. one durable write for
// the whole run; all other requests are handled one by one in arrival order,
// so every request sees the effect of every request before it, exactly as if
// they had been handled singly. Replies are only produced after the write,
// so an OK reply means "acknowledged" (durable).
//
// Sampling uses the service's own std::mt19937_64, seeded from
// ServiceOptions::seed, so a fixed seed and request sequence give the same
// opponents.
//
// Thread-safety: not thread-safe (one thread drives it, like the League).
#ifndef LUXRL_LEAGUE_SERVICE_H_
#define LUXRL_LEAGUE_SERVICE_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/league.h"
#include "league/protocol.h"
#include "league/sampling.h"
#include "proto/league.pb.h"

namespace luxrl::league {

struct ServiceOptions {
  // Requests bigger than this are rejected (RESOURCE_EXHAUSTED) unparsed.
  int64_t max_request_bytes = int64_t{256} << 20;
  // Most blob bytes in one GetCheckpoint reply; bigger blobs are fetched in
  // chunks (LeagueClient::GetCheckpoint does that).
  int64_t max_chunk_bytes = int64_t{16} << 20;
  int32_t max_sample_count = 4096;          // SampleOpponent.count
  int32_t max_reports_per_request = 65536;  // ReportResult.results
  // Used when a SampleOpponent request has no mixture.
  SamplerConfig default_sampler;
  uint64_t seed = 0;

  // InvalidArgument for non-positive limits or a bad default sampler.
  absl::Status Validate() const;
};

class LeagueService {
 public:
  // `league` is not owned and must outlive the service. CHECK-fails on
  // options that do not Validate() (callers validate user input first).
  LeagueService(League* league, const ServiceOptions& options);

  // Receives the serialized LeagueReply of requests[index].
  using ReplySink = std::function<void(size_t index, std::string reply)>;

  // Handles requests in arrival order (see the top of this file) and hands
  // each request's serialized LeagueReply to `sink`, in order, as soon as it
  // is final (a report's once its run is committed), keeping no reply
  // after that: so a caller that sends each reply at once holds one big
  // reply (a GetCheckpoint chunk) at a time, not a batch of them. The
  // requests' bytes are all read before the first reply goes out.
  void HandleBatch(const std::vector<std::string_view>& requests,
                   const ReplySink& sink);
  // The same, returning the replies, aligned with the requests.
  std::vector<std::string> HandleBatch(
      const std::vector<std::string_view>& requests);
  std::string Handle(std::string_view request);

  // Named counters: "requests.<kind>" per request kind handled,
  // "rejected.<reason>" per rejected request (malformed, oversized,
  // bad_version, no_body, invalid_argument, not_found, ...: the reason is
  // the error's code in lower case for requests that parsed), "commits"
  // (ReportResults calls), "reports.accepted", "reports.rejected",
  // "batches" and "batched_requests" (HandleBatch calls and their sizes).
  // A Stats request reports these after the league's own counters
  // ("league.<counter>", LeagueCounters) and what League::Open() repaired
  // ("league.recovery.<counter>", RecoveryCounters).
  const std::map<std::string, int64_t>& counters() const { return counters_; }
  // Adds `delta` to a counter (the server counts transport-level problems,
  // e.g. badly framed messages, here too).
  void Count(const std::string& name, int64_t delta = 1);

  // A serialized error reply (request_id 0 when the request did not parse).
  static std::string ErrorReply(uint64_t request_id,
                                const absl::Status& status);

  const League& league() const { return *league_; }
  const ServiceOptions& options() const { return options_; }

 private:
  // A parsed request, or the reply that rejects it.
  struct Parsed;
  Parsed Parse(std::string_view bytes);
  proto::LeagueReply HandleOne(const proto::LeagueRequest& request);
  proto::LeagueReply Register(const proto::RegisterCheckpointRequest& request);
  proto::LeagueReply Sample(const proto::SampleOpponentRequest& request);
  proto::LeagueReply GetCheckpoint(const proto::GetCheckpointRequest& request);
  proto::LeagueReply ListPool();
  proto::LeagueReply Leaderboard(const proto::LeaderboardRequest& request);
  proto::LeagueReply Stats(bool brief);
  void Reject(const absl::Status& status);

  League* league_;
  ServiceOptions options_;
  std::mt19937_64 rng_;
  std::map<std::string, int64_t> counters_;
  // When each named client (LeagueRequest.client) was last heard from
  // (MonotonicMicros); at most kMaxClientsSeen, the longest silent go first.
  std::map<std::string, int64_t> client_seen_;
  void SeeClient(const std::string& client);
  int64_t start_micros_ = 0;
  // The last blob GetCheckpoint read (for the following chunks).
  int64_t cached_blob_id_ = -1;
  std::string cached_blob_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_SERVICE_H_
