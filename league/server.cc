#include "league/server.h"

#include <fcntl.h>
#include <unistd.h>

#include <utility>

#include "absl/strings/str_cat.h"

namespace luxrl::league {

absl::StatusOr<std::unique_ptr<LeagueServer>> LeagueServer::Create(
    League* league, const ServerOptions& options, zmq::context_t& context) {
  if (league == nullptr) return absl::InvalidArgumentError("no league");
  if (options.max_batch <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_batch must be > 0, got ", options.max_batch));
  }
  if (absl::Status s = options.service.Validate(); !s.ok()) return s;
  if (absl::Status s =
          net::CheckBindEndpoint(options.endpoint, options.allow_public_bind);
      !s.ok()) {
    return s;
  }
  net::SocketOptions socket_options;
  // ZeroMQ drops a peer that sends more than this; between 1x and 2x the
  // service's limit the client gets a clear error reply instead.
  socket_options.max_message_bytes =
      options.service.max_request_bytes > (int64_t{1} << 61)
          ? -1
          : 2 * options.service.max_request_bytes + 4096;
  socket_options.receive_high_water_mark = 100000;
  socket_options.send_high_water_mark = 100000;
  absl::StatusOr<net::Socket> socket =
      net::Socket::Create(context, zmq::socket_type::router, socket_options);
  if (!socket.ok()) return socket.status();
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
      stop_write_fd_(stop_write_fd) {}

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
  std::vector<net::Frames> messages;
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
    messages.clear();
    while (static_cast<int>(messages.size()) < options_.max_batch) {
      absl::StatusOr<net::Frames> frames = socket_.Receive(0);
      if (absl::IsDeadlineExceeded(frames.status())) break;
      if (!frames.ok()) return frames.status();
      messages.push_back(*std::move(frames));
    }
    if (absl::Status s = ServeRound(messages); !s.ok()) return s;
  }
}

absl::Status LeagueServer::ServeRound(std::vector<net::Frames>& messages) {
  std::vector<std::string_view> payloads;
  std::vector<size_t> served;  // message index of each payload
  std::vector<std::string> framing_errors(messages.size());
  for (size_t i = 0; i < messages.size(); ++i) {
    const net::Frames& frames = messages[i];
    if (frames.size() == 3 && frames[1].size() == 0) {
      payloads.push_back(net::FrameView(frames[2]));
      served.push_back(i);
      continue;
    }
    service_->Count("rejected.framing");
    framing_errors[i] = LeagueService::ErrorReply(
        0, absl::InvalidArgumentError(absl::StrCat(
               "badly framed message: ", frames.size() - 1,
               " frames after the identity; send [empty, LeagueRequest] from "
               "a DEALER socket")));
  }
  std::vector<std::string> replies = service_->HandleBatch(payloads);
  // Replies go out in arrival order, so a pipelining peer gets them in the
  // order it asked.
  size_t next_reply = 0;
  for (size_t i = 0; i < messages.size(); ++i) {
    const net::Frames& frames = messages[i];
    std::string_view reply;
    if (next_reply < served.size() && served[next_reply] == i) {
      reply = replies[next_reply++];
    } else if (frames.empty()) {
      continue;
    } else {
      reply = framing_errors[i];
    }
    if (absl::Status s = socket_.SendStrings(
            {net::FrameView(frames[0]), std::string_view(), reply});
        !s.ok()) {
      service_->Count("send_failed");
    }
  }
  return absl::OkStatus();
}

}  // namespace luxrl::league
