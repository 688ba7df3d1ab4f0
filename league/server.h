// league_server's core: a LeagueService behind a ZeroMQ ROUTER socket.
//
// Protocol on the wire: a client (DEALER) sends [empty, LeagueRequest]; the
// ROUTER sees [identity, empty, request] and answers [identity, empty,
// LeagueReply]. A message of any other shape is rejected as soon as it is
// received (its frames are freed at once): an error reply when it has an
// identity, counted ("rejected.framing"). A frame over twice the service's
// max_request_bytes (+ 4 KiB) makes ZeroMQ drop that connection
// (ZMQ_MAXMSGSIZE); a request over max_request_bytes but within that gets
// an error reply ("rejected.oversized").
//
// Serving: one thread. Each round waits for a message, then takes every
// message already queued, up to max_batch messages and max_round_bytes of
// requests, and hands them to LeagueService::HandleBatch, which
// group-commits runs of reports; so under load many reports share one
// durable write. Replies go out one by one as they are ready, in arrival
// order.
//
// Memory is bounded, by these options (ServerOptions) and the service's:
//  - ZeroMQ queues at most receive_hwm received messages per connection
//    (then it stops reading from that peer) plus the one arriving; every
//    frame is within the limit above.
//  - A round holds at most max_round_bytes of requests plus one request,
//    their parsed copies, and one reply (plus the replies of a run of
//    reports until its commit).
//  - Replies handed to ZeroMQ and not yet written to their connection's
//    socket (a client that does not read its replies) are at most
//    max_queued_reply_bytes_per_client per client and
//    max_queued_reply_bytes in all; a reply that does not fit is dropped and
//    counted ("dropped.reply_queue_full"). One reply always fits while none
//    is queued for its client, so a reply is at most the largest of:
//    max_chunk_bytes of blob (GetCheckpoint), the pool (ListPool,
//    Leaderboard), max_sample_count entries (SampleOpponent).
//  - The service keeps the last blob it read (for the following chunks).
// So requests cost at most about (receive_hwm + 1) x (2 max_request_bytes
// + 4 KiB) per connection plus max_round_bytes, and replies at most
// max_queued_reply_bytes plus one reply in the making (LeagueServerMemoryTest:
// with 1 MiB requests and 4 MiB chunks, over 1 GiB of hostile traffic grows
// the server by less than 200 MB). Two limits remain: each connection has
// its own receive queue (nothing here limits the number of connections),
// and ZeroMQ assembles a whole multipart message before the server sees
// any of it, limiting only each frame's size, so a message of many frames
// costs its full size (and about 64 bytes per frame) until it has arrived
// and is rejected.
//
// Sending never blocks: a reply to a peer that is gone, or that ZeroMQ has
// no room for, is dropped and counted ("send_failed",
// "dropped.reply_queue_full").
//
// Thread-safety: Serve() runs on one thread. Stop() may be called from any
// thread and from a signal handler (it only write()s to a pipe). counters()
// and league() only while Serve() is not running.
#ifndef LUXRL_LEAGUE_SERVER_H_
#define LUXRL_LEAGUE_SERVER_H_

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/net/zmq_util.h"
#include "league/league.h"
#include "league/service.h"

namespace luxrl::league {

struct ServerOptions {
  // tcp://HOST:PORT (port 0 = ephemeral; endpoint() tells the real one),
  // ipc:// or inproc://. Loopback unless allow_public_bind and curve.
  std::string endpoint = kDefaultLeagueEndpoint;
  bool allow_public_bind = false;
  // The run's CURVE keys (common/net/curve.h), null = plain TCP.
  std::shared_ptr<const net::CurveKeys> curve;
  ServiceOptions service;
  int max_batch = 1024;  // messages per round; > 0
  // The memory bounds (see the top of this file); all > 0.
  // Received messages ZeroMQ queues per connection (ZMQ_RCVHWM); beyond it
  // the peer waits (TCP backpressure), nothing is lost.
  int receive_hwm = 4;
  // Request bytes a round takes before it stops taking messages (it always
  // takes one).
  int64_t max_round_bytes = int64_t{64} << 20;
  // Reply bytes waiting in ZeroMQ (not yet written to the socket), per
  // client and in all.
  int64_t max_queued_reply_bytes_per_client = int64_t{32} << 20;
  int64_t max_queued_reply_bytes = int64_t{256} << 20;
};

class LeagueServer {
 public:
  // Validates the options, binds. `league` is not owned and must outlive
  // the server; `context` too. Errors: InvalidArgument (options, endpoint,
  // public bind without the flag), Unavailable (address in use).
  static absl::StatusOr<std::unique_ptr<LeagueServer>> Create(
      League* league, const ServerOptions& options, zmq::context_t& context);

  ~LeagueServer();
  LeagueServer(const LeagueServer&) = delete;
  LeagueServer& operator=(const LeagueServer&) = delete;

  // The bound endpoint, e.g. tcp://127.0.0.1:43117.
  const std::string& endpoint() const { return endpoint_; }

  // Serves until Stop(). Returns OK after a Stop(), or an error if the
  // socket fails (the league is left consistent: every acknowledged request
  // is durable).
  absl::Status Serve();
  // Makes Serve() return after the round in progress. Async-signal-safe.
  void Stop();

  const LeagueService& service() const { return *service_; }

 private:
  // A received message: its identity and request, or the reply that
  // rejects it.
  struct Incoming;
  // Bytes of replies that ZeroMQ holds; shared with its I/O thread, which
  // counts them down as it frees the messages it has written.
  using ReplyBytes = std::shared_ptr<std::atomic<int64_t>>;

  LeagueServer(ServerOptions options, net::Socket socket, std::string endpoint,
               std::unique_ptr<LeagueService> service, int stop_read_fd,
               int stop_write_fd);
  // Takes a message apart; one of another shape becomes its error reply.
  Incoming Admit(net::Frames frames);
  // Handles the messages of one round, sending each reply when ready.
  void ServeRound(std::vector<Incoming>& round);
  // Sends `reply` to `identity` without blocking, if it fits the reply
  // bounds; else drops it (counted).
  void SendReply(zmq::message_t identity, std::string reply);

  ServerOptions options_;
  net::Socket socket_;
  std::string endpoint_;
  std::unique_ptr<LeagueService> service_;
  int stop_read_fd_;
  int stop_write_fd_;
  // Queued reply bytes by client identity, and in all.
  std::map<std::string, ReplyBytes> client_reply_bytes_;
  size_t next_sweep_ = 64;  // size of client_reply_bytes_ that prunes it
  ReplyBytes total_reply_bytes_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_SERVER_H_
