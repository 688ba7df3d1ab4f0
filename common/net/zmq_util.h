// Thin adapter over cppzmq: endpoint checks, bind/connect, multipart send and
// receive with timeouts and size limits, and a request/reply client over a
// DEALER socket. Every zmq::error_t is caught here and returned as an
// absl::Status, so callers never see a ZeroMQ exception.
//
// Thread-safety: zmq::context_t is thread-safe; sockets (and so Socket and
// DealerClient) must be used by one thread at a time.
#ifndef LUXRL_COMMON_NET_ZMQ_UTIL_H_
#define LUXRL_COMMON_NET_ZMQ_UTIL_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/net/curve.h"
#include "zmq.hpp"

namespace luxrl::net {

// The parts of a "tcp://HOST:PORT", "ipc://PATH" or "inproc://NAME" endpoint.
struct Endpoint {
  std::string transport;  // "tcp", "ipc", "inproc"
  std::string address;    // everything after "://"
  std::string host;       // tcp only ("*" for every interface)
  std::string port;       // tcp only ("*" or "0" for an ephemeral port)
};

// InvalidArgument with the reason for anything else (unknown transport,
// missing host or port, a port that is not a number in 0..65535 or "*").
absl::StatusOr<Endpoint> ParseEndpoint(std::string_view endpoint);

// True for inproc, ipc, and tcp on 127.0.0.1 / localhost / [::1].
bool IsLoopback(const Endpoint& endpoint);

// Checks that a server may bind `endpoint`: it must parse, and bind loopback
// unless allow_public is set and the run has CURVE keys (`curve`);
// InvalidArgument naming what is missing otherwise.
absl::Status CheckBindEndpoint(std::string_view endpoint, bool allow_public,
                               bool curve);

// One multipart message.
using Frames = std::vector<zmq::message_t>;

struct SocketOptions {
  int linger_ms = 0;
  // Largest message the socket accepts from a peer; a bigger one makes
  // ZeroMQ drop that connection. -1 = no limit.
  int64_t max_message_bytes = -1;
  int send_high_water_mark = 1000;
  int receive_high_water_mark = 1000;
  // The kernel's socket buffers (SO_SNDBUF / SO_RCVBUF), -1 = the OS's
  // default. High-water marks count messages in ZeroMQ's queues only; for
  // small messages the default kernel buffers hold hundreds more, so
  // back-pressure that must start soon needs small ones too.
  int send_buffer_bytes = -1;
  int receive_buffer_bytes = -1;
  // The run's CURVE keys (common/net/curve.h), null = plain TCP. With keys,
  // Bind makes a CURVE server that admits only the run's clients and Connect
  // a CURVE client that talks only to the run's servers. Without them, tcp
  // off loopback is refused by Bind and Connect.
  std::shared_ptr<const CurveKeys> curve;
};

// A socket with Status-returning operations.
class Socket {
 public:
  // Errors: Internal with ZeroMQ's message (e.g. a terminated context).
  static absl::StatusOr<Socket> Create(zmq::context_t& context,
                                       zmq::socket_type type,
                                       const SocketOptions& options = {});

  Socket(Socket&&) = default;
  Socket& operator=(Socket&&) = default;

  // Binds and returns the resolved endpoint (ZMQ_LAST_ENDPOINT), e.g.
  // tcp://127.0.0.1:43117 for tcp://127.0.0.1:0. Unavailable (address in
  // use) or InvalidArgument (bad endpoint) with the endpoint named.
  // Every host IsLoopback accepts works for Bind and Connect: "localhost"
  // means 127.0.0.1 (tcp://localhost:0 binds e.g. tcp://127.0.0.1:43117),
  // and IPv6 addresses ([::1]) turn ZMQ_IPV6 on for the socket.
  // FailedPrecondition for tcp off loopback without CURVE keys.
  absl::StatusOr<std::string> Bind(const std::string& endpoint);
  absl::Status Connect(const std::string& endpoint);
  // SUB sockets: receive messages whose first frame starts with `prefix`
  // ("" = all).
  absl::Status Subscribe(std::string_view prefix);

  // Sends all frames as one message. Blocks at most timeout_ms (-1 =
  // forever); DeadlineExceeded when the peer does not take it in time.
  absl::Status Send(Frames& frames, int timeout_ms = -1);
  // Convenience: frames copied from strings.
  absl::Status SendStrings(const std::vector<std::string_view>& frames,
                           int timeout_ms = -1);

  // Receives one whole message, waiting at most timeout_ms (-1 = forever, 0
  // = only what is already there); DeadlineExceeded when none came.
  absl::StatusOr<Frames> Receive(int timeout_ms = -1);

  // For zmq_poll.
  zmq::socket_t& raw() { return *socket_; }

 private:
  Socket(zmq::context_t* context, std::shared_ptr<const CurveKeys> curve,
         std::unique_ptr<zmq::socket_t> socket)
      : context_(context), curve_(std::move(curve)), socket_(std::move(socket)) {}
  absl::Status CheckPlainTextAllowed(const Endpoint& parsed,
                                     const std::string& endpoint,
                                     std::string_view verb) const;

  zmq::context_t* context_;
  std::shared_ptr<const CurveKeys> curve_;
  std::shared_ptr<ZapHandler> zap_;  // outlives socket_ (declared before it)
  std::unique_ptr<zmq::socket_t> socket_;
};

// Waits until `socket` is readable or the file descriptor `fd` (>= 0; e.g.
// a pipe a signal handler writes to) is, at most timeout_ms (-1 = forever).
// Returns {socket_readable, fd_readable}; Internal on a poll error other
// than an interrupted call (EINTR returns {false, false}).
struct PollResult {
  bool socket_readable = false;
  bool fd_readable = false;
};
absl::StatusOr<PollResult> PollSocketAndFd(Socket& socket, int fd,
                                           int timeout_ms);

// Which of `sockets` are readable, waiting at most timeout_ms (-1 =
// forever) for any; all false on an interrupted call (EINTR).
absl::StatusOr<std::vector<bool>> PollReadable(
    const std::vector<Socket*>& sockets, int timeout_ms);

// Request/reply over a DEALER socket: sends [empty, request], waits for
// [empty, reply]. After a timeout the socket is replaced by a fresh one, so a
// late reply to an abandoned request can never be mistaken for the answer
// to the next one.
class DealerClient {
 public:
  struct Options {
    std::string endpoint;
    int timeout_ms = 5000;                       // per Call; > 0
    int64_t max_reply_bytes = int64_t{1} << 30;  // > 0, or -1 = no limit
    std::shared_ptr<const CurveKeys> curve;      // see SocketOptions::curve
  };

  // Connecting does not wait for the server (ZeroMQ connects lazily); a
  // missing server shows up as DeadlineExceeded on Call. InvalidArgument
  // for a bad endpoint or timeout.
  static absl::StatusOr<std::unique_ptr<DealerClient>> Create(
      zmq::context_t& context, const Options& options);

  // DeadlineExceeded (naming the endpoint and the timeout) when no reply
  // came in time; InvalidArgument for a reply that is not [empty, payload].
  absl::StatusOr<std::string> Call(std::string_view request);

  // Replaces the socket by a fresh connection, dropping anything queued on
  // the old one (for callers that found a reply out of step).
  absl::Status Reconnect();

  const Options& options() const { return options_; }

 private:
  DealerClient(zmq::context_t& context, Options options, Socket socket)
      : context_(&context),
        options_(std::move(options)),
        socket_(std::move(socket)) {}

  zmq::context_t* context_;
  Options options_;
  Socket socket_;
};

// The bytes of a frame.
inline std::string_view FrameView(const zmq::message_t& frame) {
  return std::string_view(static_cast<const char*>(frame.data()), frame.size());
}

}  // namespace luxrl::net

#endif  // LUXRL_COMMON_NET_ZMQ_UTIL_H_
