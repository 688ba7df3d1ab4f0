// league_server's core: a LeagueService behind a ZeroMQ ROUTER socket.
//
// Protocol on the wire: a client (DEALER) sends [empty, LeagueRequest]; the
// ROUTER sees [identity, empty, request] and answers [identity, empty,
// LeagueReply]. A message with another framing gets an error reply when it
// has an identity and is counted ("rejected.framing"). Messages over twice
// the service's max_request_bytes are dropped by ZeroMQ itself (it closes
// that connection) so memory stays bounded; smaller oversized ones get an
// error reply.
//
// Serving: one thread. Each round waits for a message, then takes every
// message already queued (up to max_batch) and hands them to
// LeagueService::HandleBatch, which group-commits runs of reports; so under
// load many reports share one durable write.
//
// Thread-safety: Serve() runs on one thread. Stop() may be called from any
// thread and from a signal handler (it only write()s to a pipe). counters()
// and league() only while Serve() is not running.
#ifndef LUXRL_LEAGUE_SERVER_H_
#define LUXRL_LEAGUE_SERVER_H_

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/net/zmq_util.h"
#include "league/league.h"
#include "league/service.h"

namespace luxrl::league {

struct ServerOptions {
  // tcp://HOST:PORT (port 0 = ephemeral; endpoint() tells the real one),
  // ipc:// or inproc://. Loopback unless allow_public_bind.
  std::string endpoint = kDefaultLeagueEndpoint;
  bool allow_public_bind = false;
  ServiceOptions service;
  int max_batch = 1024;  // messages per round; > 0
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
  LeagueServer(ServerOptions options, net::Socket socket, std::string endpoint,
               std::unique_ptr<LeagueService> service, int stop_read_fd,
               int stop_write_fd);
  // Handles the messages of one round.
  absl::Status ServeRound(std::vector<net::Frames>& messages);

  ServerOptions options_;
  net::Socket socket_;
  std::string endpoint_;
  std::unique_ptr<LeagueService> service_;
  int stop_read_fd_;
  int stop_write_fd_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_SERVER_H_
