#include "league/server.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <iterator>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"

namespace luxrl::league {
namespace {

// ZMQ_SNDHWM: a backstop only; replies are bounded by bytes (SendReply).
constexpr int kSendHighWaterMark = 100000;

// A reply's bytes while ZeroMQ holds them, and the counters they are part
// of.
struct HeldReply {
  std::string bytes;
  std::shared_ptr<std::atomic<int64_t>> client;
  std::shared_ptr<std::atomic<int64_t>> total;
};

// ZeroMQ's free function for a sent reply's data (called once it has been
// written to the socket, or dropped; on ZeroMQ's I/O thread or ours).
void FreeHeldReply(void* /*data*/, void* hint) {
  auto* held = static_cast<HeldReply*>(hint);
  const auto size = static_cast<int64_t>(held->bytes.size());
  held->client->fetch_sub(size);
  held->total->fetch_sub(size);
  delete held;
}

}  // namespace

struct LeagueServer::Incoming {
  zmq::message_t identity;
  zmq::message_t request;   // when error_reply is empty
  std::string error_reply;  // for a message of another shape
};

absl::StatusOr<std::unique_ptr<LeagueServer>> LeagueServer::Create(
    League* league, const ServerOptions& options, zmq::context_t& context) {
  if (league == nullptr) return absl::InvalidArgumentError("no league");
  if (options.max_batch <= 0 || options.receive_hwm <= 0 ||
      options.max_round_bytes <= 0 ||
      options.max_queued_reply_bytes_per_client <= 0 ||
      options.max_queued_reply_bytes <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "server limits must be > 0: max_batch ", options.max_batch,
        ", receive_hwm ", options.receive_hwm, ", max_round_bytes ",
        options.max_round_bytes, ", max_queued_reply_bytes_per_client ",
        options.max_queued_reply_bytes_per_client, ", max_queued_reply_bytes ",
        options.max_queued_reply_bytes));
  }
  if (absl::Status s = options.service.Validate(); !s.ok()) return s;
  if (absl::Status s =
          net::CheckBindEndpoint(options.endpoint, options.allow_public_bind,
                                 options.curve != nullptr);
      !s.ok()) {
    return s;
  }
  net::SocketOptions socket_options;
  // ZeroMQ drops a peer that sends a bigger frame; between 1x and 2x the
  // service's limit the client gets a clear error reply instead.
  socket_options.max_message_bytes =
      options.service.max_request_bytes > (int64_t{1} << 61)
          ? -1
          : 2 * options.service.max_request_bytes + 4096;
  socket_options.receive_high_water_mark = options.receive_hwm;
  socket_options.curve = options.curve;
  socket_options.send_high_water_mark = kSendHighWaterMark;
  absl::StatusOr<net::Socket> socket =
      net::Socket::Create(context, zmq::socket_type::router, socket_options);
  if (!socket.ok()) return socket.status();
  try {
    // A send to a full or vanished peer fails (and is counted) instead of
    // being dropped silently.
    socket->raw().set(zmq::sockopt::router_mandatory, true);
  } catch (const zmq::error_t& error) {
    return absl::InternalError(
        absl::StrCat("setting ZMQ_ROUTER_MANDATORY: ", error.what()));
  }
  absl::StatusOr<std::string> endpoint = socket->Bind(options.endpoint);
  if (!endpoint.ok()) return endpoint.status();
  int fds[2];
  if (pipe2(fds, O_CLOEXEC | O_NONBLOCK) != 0) {
    return absl::ErrnoToStatus(errno, "creating the stop pipe");
  }
  return std::unique_ptr<LeagueServer>(
      new LeagueServer(options, *std::move(socket), *std::move(endpoint),
                       std::make_unique<LeagueService>(league, options.service),
                       fds[0], fds[1]));
}

LeagueServer::LeagueServer(ServerOptions options, net::Socket socket,
                           std::string endpoint,
                           std::unique_ptr<LeagueService> service,
                           int stop_read_fd, int stop_write_fd)
    : options_(std::move(options)),
      socket_(std::move(socket)),
      endpoint_(std::move(endpoint)),
      service_(std::move(service)),
      stop_read_fd_(stop_read_fd),
      stop_write_fd_(stop_write_fd),
      total_reply_bytes_(std::make_shared<std::atomic<int64_t>>(0)) {}

LeagueServer::~LeagueServer() {
  close(stop_read_fd_);
  close(stop_write_fd_);
}

void LeagueServer::Stop() {
  const char byte = 'x';
  // A full pipe already holds a stop request, so a failed write is fine.
  [[maybe_unused]] ssize_t ignored = write(stop_write_fd_, &byte, 1);
}

absl::Status LeagueServer::Serve() {
  std::vector<Incoming> round;
  while (true) {
    absl::StatusOr<net::PollResult> ready =
        net::PollSocketAndFd(socket_, stop_read_fd_, -1);
    if (!ready.ok()) return ready.status();
    if (ready->fd_readable) {
      char buffer[64];
      while (read(stop_read_fd_, buffer, sizeof(buffer)) > 0) {
      }
      return absl::OkStatus();
    }
    if (!ready->socket_readable) continue;  // interrupted
    round.clear();
    int64_t held = 0;
    while (static_cast<int>(round.size()) < options_.max_batch &&
           held < options_.max_round_bytes) {
      absl::StatusOr<net::Frames> frames = socket_.Receive(0);
      if (absl::IsDeadlineExceeded(frames.status())) break;
      if (!frames.ok()) return frames.status();
      if (frames->empty()) continue;
      round.push_back(Admit(*std::move(frames)));
      held += static_cast<int64_t>(round.back().request.size());
    }
    ServeRound(round);
  }
}

LeagueServer::Incoming LeagueServer::Admit(net::Frames frames) {
  Incoming incoming;
  incoming.identity = std::move(frames[0]);
  if (frames.size() == 3 && frames[1].size() == 0) {
    incoming.request = std::move(frames[2]);
    return incoming;
  }
  service_->Count("rejected.framing");
  incoming.error_reply = LeagueService::ErrorReply(
      0, absl::InvalidArgumentError(absl::StrCat(
             "badly framed message: ", frames.size() - 1,
             " frames after the identity; send [empty, LeagueRequest] from a "
             "DEALER socket")));
  return incoming;  // the other frames go now
}

void LeagueServer::ServeRound(std::vector<Incoming>& round) {
  std::vector<std::string_view> payloads;
  std::vector<size_t> served;  // message index of each payload
  for (size_t i = 0; i < round.size(); ++i) {
    if (!round[i].error_reply.empty()) continue;
    payloads.push_back(net::FrameView(round[i].request));
    served.push_back(i);
  }
  // Replies go out in arrival order, so a pipelining peer gets them in the
  // order it asked: the rejections before message `end` first.
  size_t next = 0;
  auto reject_until = [&](size_t end) {
    for (; next < end; ++next) {
      if (!round[next].error_reply.empty()) {
        SendReply(std::move(round[next].identity),
                  std::move(round[next].error_reply));
      }
    }
  };
  service_->HandleBatch(payloads, [&](size_t k, std::string reply) {
    const size_t i = served[k];
    reject_until(i);
    SendReply(std::move(round[i].identity), std::move(reply));
    round[i].request = zmq::message_t();  // read by now; free it
    next = i + 1;
  });
  reject_until(round.size());

  // Forget clients with nothing queued, now and then.
  if (client_reply_bytes_.size() >= next_sweep_) {
    for (auto it = client_reply_bytes_.begin();
         it != client_reply_bytes_.end();) {
      it = it->second->load() == 0 ? client_reply_bytes_.erase(it)
                                   : std::next(it);
    }
    next_sweep_ = std::max<size_t>(64, 2 * client_reply_bytes_.size());
  }
}

void LeagueServer::SendReply(zmq::message_t identity, std::string reply) {
  ReplyBytes& client =
      client_reply_bytes_[std::string(net::FrameView(identity))];
  if (client == nullptr) client = std::make_shared<std::atomic<int64_t>>(0);
  const auto size = static_cast<int64_t>(reply.size());
  const int64_t queued = client->load();
  const int64_t total = total_reply_bytes_->load();
  if ((queued > 0 &&
       queued + size > options_.max_queued_reply_bytes_per_client) ||
      (total > 0 && total + size > options_.max_queued_reply_bytes)) {
    service_->Count("dropped.reply_queue_full");
    return;
  }
  client->fetch_add(size);
  total_reply_bytes_->fetch_add(size);
  auto* held = new HeldReply{std::move(reply), client, total_reply_bytes_};
  net::Frames frames;
  frames.push_back(std::move(identity));
  frames.emplace_back();
  // ZeroMQ sends the bytes where they are and frees them with the counters.
  frames.emplace_back(held->bytes.data(), held->bytes.size(), &FreeHeldReply,
                      held);
  const absl::Status sent = socket_.Send(frames, /*timeout_ms=*/0);
  if (absl::IsDeadlineExceeded(sent)) {
    service_->Count("dropped.reply_queue_full");
  } else if (!sent.ok()) {
    service_->Count("send_failed");  // e.g. the peer is gone
  }
}

}  // namespace luxrl::league
