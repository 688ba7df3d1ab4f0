#include "common/net/zmq_util.h"

#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace luxrl::net {
namespace {

absl::Status ZmqError(std::string_view what, const zmq::error_t& error) {
  const std::string message =
      absl::StrCat(std::string(what), ": ", error.what());
  switch (error.num()) {
    case EADDRINUSE:
    case EADDRNOTAVAIL:
      return absl::UnavailableError(message);
    case EINVAL:
    case EPROTONOSUPPORT:
    case ENODEV:
      return absl::InvalidArgumentError(message);
    case EAGAIN:
      return absl::DeadlineExceededError(message);
    default:
      return absl::InternalError(message);
  }
}

// How ZeroMQ must be asked to bind or connect a parsed endpoint so that it
// means what IsLoopback read: ZeroMQ binds interface names and IP addresses,
// not host names, so "localhost" becomes 127.0.0.1 (for connecting too, so
// that both sides agree whatever the resolver prefers); and it takes IPv6
// addresses only with ZMQ_IPV6 set.
struct ZmqTarget {
  std::string endpoint;
  bool ipv6 = false;
};

ZmqTarget ZmqTargetOf(const Endpoint& parsed, const std::string& endpoint) {
  if (parsed.transport != "tcp") return {endpoint, false};
  if (absl::AsciiStrToLower(parsed.host) == "localhost") {
    return {absl::StrCat("tcp://127.0.0.1:", parsed.port), false};
  }
  return {endpoint, parsed.host.find(':') != std::string::npos};
}

}  // namespace

absl::StatusOr<Endpoint> ParseEndpoint(std::string_view endpoint) {
  const size_t sep = endpoint.find("://");
  const std::string quoted =
      absl::StrCat("endpoint \"", std::string(endpoint), "\"");
  if (sep == std::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(quoted,
                     " has no transport (want tcp://HOST:PORT, "
                     "ipc://PATH or inproc://NAME)"));
  }
  Endpoint out;
  out.transport = std::string(endpoint.substr(0, sep));
  out.address = std::string(endpoint.substr(sep + 3));
  if (out.address.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(quoted, " has no address"));
  }
  if (out.transport == "inproc" || out.transport == "ipc") return out;
  if (out.transport != "tcp") {
    return absl::InvalidArgumentError(
        absl::StrCat(quoted, ": unknown transport \"", out.transport,
                     "\" (want tcp, ipc or inproc)"));
  }
  const size_t colon = out.address.rfind(':');
  if (colon == std::string::npos || colon == 0 ||
      colon + 1 == out.address.size()) {
    return absl::InvalidArgumentError(absl::StrCat(quoted, " needs HOST:PORT"));
  }
  out.host = out.address.substr(0, colon);
  out.port = out.address.substr(colon + 1);
  if (out.port != "*") {
    int port = -1;
    if (!absl::SimpleAtoi(out.port, &port) || port < 0 || port > 65535) {
      return absl::InvalidArgumentError(absl::StrCat(
          quoted, ": port \"", out.port, "\" is not a number in 0..65535"));
    }
  }
  return out;
}

bool IsLoopback(const Endpoint& endpoint) {
  if (endpoint.transport != "tcp") return true;
  const std::string host = absl::AsciiStrToLower(endpoint.host);
  if (host == "localhost" || host == "[::1]" || host == "::1") return true;
  // All of 127.0.0.0/8 is the loopback interface (several "hosts" of one
  // machine in tests: 127.0.0.1, 127.0.0.2).
  const std::vector<std::string> octets = absl::StrSplit(host, '.');
  if (octets.size() != 4 || octets[0] != "127") return false;
  for (const std::string& o : octets) {
    int v = 0;
    if (o.empty() || o.size() > 3 || !absl::SimpleAtoi(o, &v) || v < 0 ||
        v > 255) {
      return false;
    }
  }
  return true;
}

absl::Status CheckBindEndpoint(std::string_view endpoint, bool allow_public,
                               bool curve) {
  absl::StatusOr<Endpoint> parsed = ParseEndpoint(endpoint);
  if (!parsed.ok()) return parsed.status();
  if (!curve && !IsLoopback(*parsed)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "refusing to bind \"", std::string(endpoint),
        "\" in plain TCP: off loopback every socket of a run needs CURVE; "
        "make the run's keys with deploy/keys.sh RUN_DIR and pass the folder "
        "(cluster.curve_keys_dir, or --curve_keys_dir)"));
  }
  if (!allow_public && !IsLoopback(*parsed)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "refusing to bind \"", std::string(endpoint),
        "\": it is not a loopback address; pass --allow_public_bind to serve "
        "other machines"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Socket> Socket::Create(zmq::context_t& context,
                                      zmq::socket_type type,
                                      const SocketOptions& options) {
  try {
    auto socket = std::make_unique<zmq::socket_t>(context, type);
    socket->set(zmq::sockopt::linger, options.linger_ms);
    socket->set(zmq::sockopt::maxmsgsize, options.max_message_bytes);
    socket->set(zmq::sockopt::sndhwm, options.send_high_water_mark);
    socket->set(zmq::sockopt::rcvhwm, options.receive_high_water_mark);
    socket->set(zmq::sockopt::sndbuf, options.send_buffer_bytes);
    socket->set(zmq::sockopt::rcvbuf, options.receive_buffer_bytes);
    return Socket(&context, options.curve, std::move(socket));
  } catch (const zmq::error_t& error) {
    return ZmqError("creating a socket", error);
  }
}

absl::Status Socket::CheckPlainTextAllowed(const Endpoint& parsed,
                                           const std::string& endpoint,
                                           std::string_view verb) const {
  if (curve_ != nullptr || IsLoopback(parsed)) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat(
      "refusing to ", std::string(verb), " \"", endpoint,
      "\" in plain TCP: off loopback every socket of a run needs CURVE; make "
      "the run's keys with deploy/keys.sh RUN_DIR and pass the folder "
      "(cluster.curve_keys_dir, or --curve_keys_dir)"));
}

absl::StatusOr<std::string> Socket::Bind(const std::string& endpoint) {
  absl::StatusOr<Endpoint> parsed = ParseEndpoint(endpoint);
  if (!parsed.ok()) return parsed.status();
  if (absl::Status s = CheckPlainTextAllowed(*parsed, endpoint, "bind");
      !s.ok()) {
    return s;
  }
  const ZmqTarget target = ZmqTargetOf(*parsed, endpoint);
  if (curve_ != nullptr && curve_->server.secret_z85.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "cannot serve \"", endpoint,
        "\" with CURVE: this host's key folder "
        "has the server's public key only (server.pub), not server.key"));
  }
  if (curve_ != nullptr && zap_ == nullptr) {
    absl::StatusOr<std::shared_ptr<ZapHandler>> zap =
        ZapHandler::Acquire(*context_, curve_);
    if (!zap.ok()) return zap.status();
    zap_ = *std::move(zap);
  }
  try {
    if (curve_ != nullptr) {
      socket_->set(zmq::sockopt::curve_server, true);
      socket_->set(zmq::sockopt::curve_secretkey,
                   Z85KeyToBinary(curve_->server.secret_z85));
      socket_->set(zmq::sockopt::zap_domain, "luxrl");
    }
    socket_->set(zmq::sockopt::ipv6, target.ipv6);
    socket_->bind(target.endpoint);
    return socket_->get(zmq::sockopt::last_endpoint);
  } catch (const zmq::error_t& error) {
    return ZmqError(absl::StrCat("binding ", endpoint), error);
  }
}

absl::Status Socket::Connect(const std::string& endpoint) {
  absl::StatusOr<Endpoint> parsed = ParseEndpoint(endpoint);
  if (!parsed.ok()) return parsed.status();
  if (absl::Status s = CheckPlainTextAllowed(*parsed, endpoint, "connect to");
      !s.ok()) {
    return s;
  }
  const ZmqTarget target = ZmqTargetOf(*parsed, endpoint);
  try {
    if (curve_ != nullptr) {
      socket_->set(zmq::sockopt::curve_serverkey,
                   Z85KeyToBinary(curve_->server.public_z85));
      socket_->set(zmq::sockopt::curve_publickey,
                   Z85KeyToBinary(curve_->client.public_z85));
      socket_->set(zmq::sockopt::curve_secretkey,
                   Z85KeyToBinary(curve_->client.secret_z85));
    }
    socket_->set(zmq::sockopt::ipv6, target.ipv6);
    socket_->connect(target.endpoint);
    return absl::OkStatus();
  } catch (const zmq::error_t& error) {
    return ZmqError(absl::StrCat("connecting to ", endpoint), error);
  }
}

absl::Status Socket::Subscribe(std::string_view prefix) {
  try {
    socket_->set(zmq::sockopt::subscribe, prefix);
    return absl::OkStatus();
  } catch (const zmq::error_t& error) {
    return ZmqError("subscribing", error);
  }
}

absl::Status Socket::Send(Frames& frames, int timeout_ms) {
  try {
    socket_->set(zmq::sockopt::sndtimeo, timeout_ms);
    for (size_t i = 0; i < frames.size(); ++i) {
      const zmq::send_flags flags = i + 1 < frames.size()
                                        ? zmq::send_flags::sndmore
                                        : zmq::send_flags::none;
      if (!socket_->send(frames[i], flags).has_value()) {
        // Only the first frame can time out: later parts of a message are
        // queued together with it.
        return absl::DeadlineExceededError(
            absl::StrCat("send timed out after ", timeout_ms, " ms"));
      }
    }
    return absl::OkStatus();
  } catch (const zmq::error_t& error) {
    return ZmqError("send", error);
  }
}

absl::Status Socket::SendStrings(const std::vector<std::string_view>& frames,
                                 int timeout_ms) {
  Frames messages;
  messages.reserve(frames.size());
  for (std::string_view frame : frames) {
    messages.emplace_back(frame.data(), frame.size());
  }
  return Send(messages, timeout_ms);
}

absl::StatusOr<Frames> Socket::Receive(int timeout_ms) {
  // A signal (e.g. the SIGTERM a process stops on) interrupts the wait with
  // EINTR; the wait goes on for the rest of its time rather than fail the
  // caller's request with an error that is not the peer's.
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(std::max(timeout_ms, 0));
  try {
    socket_->set(zmq::sockopt::rcvtimeo, timeout_ms);
    Frames frames;
    while (true) {
      zmq::message_t frame;
      zmq::recv_result_t got;
      try {
        got = socket_->recv(frame, zmq::recv_flags::none);
      } catch (const zmq::error_t& error) {
        if (error.num() != EINTR) throw;
        if (timeout_ms >= 0) {
          const auto left =
              std::chrono::duration_cast<std::chrono::milliseconds>(
                  deadline - std::chrono::steady_clock::now());
          socket_->set(zmq::sockopt::rcvtimeo,
                       static_cast<int>(std::max<int64_t>(0, left.count())));
        }
        continue;
      }
      if (!got.has_value()) {
        if (frames.empty()) {
          return absl::DeadlineExceededError(
              absl::StrCat("no message within ", timeout_ms, " ms"));
        }
        // The rest of a multipart message arrives atomically with its first
        // part, so this does not happen; keep going rather than split it.
        continue;
      }
      const bool more = frame.more();
      frames.push_back(std::move(frame));
      if (!more) return frames;
    }
  } catch (const zmq::error_t& error) {
    return ZmqError("receive", error);
  }
}

absl::StatusOr<PollResult> PollSocketAndFd(Socket& socket, int fd,
                                           int timeout_ms) {
  zmq::pollitem_t items[2] = {
      {socket.raw().handle(), 0, ZMQ_POLLIN, 0},
      {nullptr, fd, ZMQ_POLLIN, 0},
  };
  try {
    zmq::poll(items, fd >= 0 ? 2 : 1, std::chrono::milliseconds(timeout_ms));
  } catch (const zmq::error_t& error) {
    if (error.num() == EINTR) return PollResult{};
    return ZmqError("poll", error);
  }
  PollResult result;
  result.socket_readable = (items[0].revents & ZMQ_POLLIN) != 0;
  result.fd_readable = fd >= 0 && (items[1].revents & ZMQ_POLLIN) != 0;
  return result;
}

absl::StatusOr<std::vector<bool>> PollReadable(
    const std::vector<Socket*>& sockets, int timeout_ms) {
  std::vector<zmq::pollitem_t> items;
  items.reserve(sockets.size());
  for (Socket* socket : sockets) {
    items.push_back({socket->raw().handle(), 0, ZMQ_POLLIN, 0});
  }
  std::vector<bool> readable(sockets.size(), false);
  try {
    zmq::poll(items.data(), items.size(),
              std::chrono::milliseconds(timeout_ms));
  } catch (const zmq::error_t& error) {
    if (error.num() == EINTR) return readable;
    return ZmqError("poll", error);
  }
  for (size_t i = 0; i < items.size(); ++i) {
    readable[i] = (items[i].revents & ZMQ_POLLIN) != 0;
  }
  return readable;
}

absl::StatusOr<std::unique_ptr<DealerClient>> DealerClient::Create(
    zmq::context_t& context, const Options& options) {
  if (options.timeout_ms <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("timeout must be > 0 ms, got ", options.timeout_ms));
  }
  if (options.max_reply_bytes == 0 || options.max_reply_bytes < -1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_reply_bytes must be > 0 or -1, got ", options.max_reply_bytes));
  }
  absl::StatusOr<Endpoint> parsed = ParseEndpoint(options.endpoint);
  if (!parsed.ok()) return parsed.status();
  SocketOptions socket_options;
  socket_options.max_message_bytes = options.max_reply_bytes;
  socket_options.curve = options.curve;
  absl::StatusOr<Socket> socket =
      Socket::Create(context, zmq::socket_type::dealer, socket_options);
  if (!socket.ok()) return socket.status();
  if (absl::Status s = socket->Connect(options.endpoint); !s.ok()) return s;
  return std::unique_ptr<DealerClient>(
      new DealerClient(context, options, *std::move(socket)));
}

absl::Status DealerClient::Reconnect() {
  SocketOptions socket_options;
  socket_options.max_message_bytes = options_.max_reply_bytes;
  socket_options.curve = options_.curve;
  absl::StatusOr<Socket> socket =
      Socket::Create(*context_, zmq::socket_type::dealer, socket_options);
  if (!socket.ok()) return socket.status();
  if (absl::Status s = socket->Connect(options_.endpoint); !s.ok()) return s;
  socket_ = *std::move(socket);
  return absl::OkStatus();
}

absl::StatusOr<std::string> DealerClient::Call(std::string_view request) {
  const std::string_view empty;
  absl::Status sent =
      socket_.SendStrings({empty, request}, options_.timeout_ms);
  absl::StatusOr<Frames> reply = sent.ok()
                                     ? socket_.Receive(options_.timeout_ms)
                                     : absl::StatusOr<Frames>(sent);
  if (!reply.ok()) {
    if (absl::Status s = Reconnect(); !s.ok()) return s;
    if (absl::IsDeadlineExceeded(reply.status())) {
      return absl::DeadlineExceededError(
          absl::StrCat("no reply from ", options_.endpoint, " within ",
                       options_.timeout_ms, " ms (is the server running?)"));
    }
    return reply.status();
  }
  if (reply->size() != 2 || reply->front().size() != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("malformed reply from ", options_.endpoint, ": ",
                     reply->size(), " frames, want [empty, payload]"));
  }
  return std::string(FrameView(reply->back()));
}

}  // namespace luxrl::net
