#include "common/net/curve.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace luxrl::net {
namespace {

constexpr char kServerKeyFile[] = "server.key";
constexpr char kClientKeyFile[] = "client.key";
// The server's public key alone: what hosts that only connect need.
constexpr char kServerPublicFile[] = "server.pub";
constexpr char kZapEndpoint[] = "inproc://zeromq.zap.01";

std::string PathIn(const std::string& dir, const char* file) {
  return absl::StrCat(dir, "/", file);
}

absl::Status WriteKeyFile(const std::string& path, const CurveKeyPair& pair) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
  if (fd < 0) {
    const std::string why = std::strerror(errno);
    if (errno == EEXIST) {
      return absl::AlreadyExistsError(absl::StrCat(
          path,
          " exists: a run's keys are made once (delete the folder to "
          "make new ones, then restart every process of the run)"));
    }
    return absl::InternalError(absl::StrCat("creating ", path, ": ", why));
  }
  const std::string text =
      pair.secret_z85.empty()
          ? absl::StrCat("public ", pair.public_z85, "\n")
          : absl::StrCat("public ", pair.public_z85, "\nsecret ",
                         pair.secret_z85, "\n");
  const ssize_t written = ::write(fd, text.data(), text.size());
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (written != static_cast<ssize_t>(text.size()) || !synced) {
    return absl::InternalError(absl::StrCat("writing ", path));
  }
  return absl::OkStatus();
}

absl::StatusOr<CurveKeyPair> NewPair() {
  char public_z85[41] = {};
  char secret_z85[41] = {};
  if (zmq_curve_keypair(public_z85, secret_z85) != 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "this libzmq cannot make CURVE keys: ", zmq_strerror(zmq_errno())));
  }
  return CurveKeyPair{public_z85, secret_z85};
}

bool IsZ85Key(const std::string& text) {
  if (text.size() != 40) return false;
  uint8_t binary[32];
  return zmq_z85_decode(binary, text.c_str()) != nullptr;
}

absl::StatusOr<CurveKeyPair> ReadKeyFile(const std::string& path,
                                         bool public_only = false) {
  struct stat info;
  if (::stat(path.c_str(), &info) != 0) {
    return absl::NotFoundError(
        absl::StrCat("CURVE key file ", path, ": ", std::strerror(errno),
                     " (make the run's keys with deploy/keys.sh RUN_DIR)"));
  }
  if ((info.st_mode & 077) != 0) {
    return absl::PermissionDeniedError(absl::StrCat(
        "CURVE key file ", path, " can be read by others (mode ",
        absl::StrFormat("%o", info.st_mode & 0777), "); chmod 600 it"));
  }
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  if (!in.good() && !in.eof()) {
    return absl::InternalError(absl::StrCat("reading ", path));
  }
  CurveKeyPair pair;
  for (absl::string_view line : absl::StrSplit(text.str(), '\n')) {
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    if (absl::ConsumePrefix(&line, "public ")) {
      pair.public_z85 = std::string(line);
    } else if (absl::ConsumePrefix(&line, "secret ")) {
      pair.secret_z85 = std::string(line);
    } else {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": expected lines \"public Z85\" and \"secret Z85\""));
    }
  }
  if (public_only) {
    if (!IsZ85Key(pair.public_z85) || !pair.secret_z85.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": needs a 40-character Z85 public key and no secret"));
    }
  } else if (!IsZ85Key(pair.public_z85) || !IsZ85Key(pair.secret_z85)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": needs a 40-character Z85 public and secret key"));
  }
  return pair;
}

std::mutex& RegistryMutex() {
  static std::mutex* mutex = new std::mutex;
  return *mutex;
}
std::map<zmq::context_t*, std::weak_ptr<ZapHandler>>& Registry() {
  static auto* registry =
      new std::map<zmq::context_t*, std::weak_ptr<ZapHandler>>;
  return *registry;
}

}  // namespace

std::string Z85KeyToBinary(const std::string& z85) {
  std::string binary(32, '\0');
  zmq_z85_decode(reinterpret_cast<uint8_t*>(binary.data()), z85.c_str());
  return binary;
}

absl::Status WriteCurveKeys(const std::string& dir) {
  if (::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST) {
    return absl::InternalError(
        absl::StrCat("creating ", dir, ": ", std::strerror(errno)));
  }
  if (::chmod(dir.c_str(), 0700) != 0) {
    return absl::InternalError(
        absl::StrCat("chmod 700 ", dir, ": ", std::strerror(errno)));
  }
  for (const char* file : {kServerKeyFile, kServerPublicFile, kClientKeyFile}) {
    if (::access(PathIn(dir, file).c_str(), F_OK) == 0) {
      return absl::AlreadyExistsError(absl::StrCat(
          PathIn(dir, file),
          " exists: a run's keys are made once (delete "
          "them to make new ones, then restart every process of the run)"));
    }
  }
  absl::StatusOr<CurveKeyPair> server = NewPair();
  if (!server.ok()) return server.status();
  absl::StatusOr<CurveKeyPair> client = NewPair();
  if (!client.ok()) return client.status();
  // The client pair and the server's public key first: a folder with
  // server.key is complete.
  if (absl::Status s = WriteKeyFile(PathIn(dir, kClientKeyFile), *client);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = WriteKeyFile(PathIn(dir, kServerPublicFile),
                                    CurveKeyPair{server->public_z85, ""});
      !s.ok()) {
    return s;
  }
  return WriteKeyFile(PathIn(dir, kServerKeyFile), *server);
}

absl::StatusOr<std::shared_ptr<const CurveKeys>> LoadCurveKeys(
    const std::string& dir) {
  if (!zmq_has("curve")) {
    return absl::FailedPreconditionError(
        "this libzmq was built without CURVE (libsodium)");
  }
  auto keys = std::make_shared<CurveKeys>();
  // A host that only connects has the server's public key alone.
  const bool serves = ::access(PathIn(dir, kServerKeyFile).c_str(), F_OK) == 0;
  absl::StatusOr<CurveKeyPair> server =
      serves
          ? ReadKeyFile(PathIn(dir, kServerKeyFile))
          : ReadKeyFile(PathIn(dir, kServerPublicFile), /*public_only=*/true);
  if (!server.ok()) return server.status();
  absl::StatusOr<CurveKeyPair> client =
      ReadKeyFile(PathIn(dir, kClientKeyFile));
  if (!client.ok()) return client.status();
  keys->server = *std::move(server);
  keys->client = *std::move(client);
  return std::shared_ptr<const CurveKeys>(std::move(keys));
}

absl::StatusOr<std::shared_ptr<const CurveKeys>> LoadCurveKeysIfSet(
    const std::string& dir) {
  if (dir.empty()) return std::shared_ptr<const CurveKeys>();
  return LoadCurveKeys(dir);
}

absl::StatusOr<std::shared_ptr<ZapHandler>> ZapHandler::Acquire(
    zmq::context_t& context, std::shared_ptr<const CurveKeys> keys) {
  // A handler that is being destroyed still holds the ZAP endpoint until
  // its thread has closed the socket; binding again waits for that.
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (true) {
    {
      std::lock_guard<std::mutex> lock(RegistryMutex());
      if (std::shared_ptr<ZapHandler> existing = Registry()[&context].lock()) {
        if (existing->keys_->client.public_z85 != keys->client.public_z85) {
          return absl::FailedPreconditionError(
              "this ZeroMQ context already serves CURVE with other keys");
        }
        return existing;
      }
      std::shared_ptr<ZapHandler> handler(new ZapHandler(keys));
      try {
        zmq::socket_t socket(context, zmq::socket_type::rep);
        socket.set(zmq::sockopt::linger, 0);
        socket.bind(kZapEndpoint);
        handler->thread_ =
            std::thread(&ZapHandler::Serve, handler.get(), std::move(socket));
        Registry()[&context] = handler;
        return handler;
      } catch (const zmq::error_t& error) {
        if (error.num() != EADDRINUSE ||
            std::chrono::steady_clock::now() > deadline) {
          return absl::InternalError(
              absl::StrCat("starting the ZAP handler: ", error.what()));
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

ZapHandler::~ZapHandler() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

void ZapHandler::Serve(zmq::socket_t socket) {
  // libzmq's CURVE server admits every client that knows the server key
  // when no ZAP handler answers (ZMQ_ZAP_ENFORCE_DOMAIN is a draft option),
  // so this thread must not end while the process serves: no signal is
  // delivered here (no EINTR), an interrupted call is retried anyway, and
  // any other failure ends the process.
  sigset_t all;
  sigfillset(&all);
  pthread_sigmask(SIG_BLOCK, &all, nullptr);
  try {
    while (!stop_.load()) {
      zmq::pollitem_t item{socket.handle(), 0, ZMQ_POLLIN, 0};
      int ready = 0;
      try {
        ready = zmq::poll(&item, 1, std::chrono::milliseconds(100));
      } catch (const zmq::error_t& error) {
        if (error.num() == EINTR) continue;
        throw;
      }
      if (ready == 0) continue;
      std::vector<zmq::message_t> request;
      while (true) {
        zmq::message_t frame;
        zmq::recv_result_t got;
        try {
          got = socket.recv(frame, zmq::recv_flags::none);
        } catch (const zmq::error_t& error) {
          if (error.num() == EINTR) continue;
          throw;
        }
        if (!got) break;
        const bool more = frame.more();
        request.push_back(std::move(frame));
        if (!more) break;
      }
      // RFC 27: version, request id, domain, address, identity, mechanism,
      // credentials (for CURVE the client's 32-byte public key).
      auto text = [&](size_t i) {
        return i < request.size() ? request[i].to_string() : std::string();
      };
      const bool admit = request.size() >= 7 && text(0) == "1.0" &&
                         text(5) == "CURVE" && text(6) == client_public_binary_;
      if (!admit && refused_.fetch_add(1) < 10) {
        std::fprintf(stderr,
                     "zap: refused a %s connection from %s (not this run's "
                     "client key)\n",
                     text(5).c_str(), text(3).c_str());
      }
      const std::vector<std::string> reply = {
          "1.0",
          text(1),
          admit ? "200" : "400",
          admit ? "OK" : "not this run's client key",
          admit ? "client" : "",
          ""};
      for (size_t i = 0; i < reply.size(); ++i) {
        socket.send(zmq::buffer(reply[i]), i + 1 < reply.size()
                                               ? zmq::send_flags::sndmore
                                               : zmq::send_flags::none);
      }
    }
  } catch (const zmq::error_t& error) {
    // A terminating context ends the handler along with the sockets it
    // guards (they fail with ETERM too). Anything else would leave them
    // open to any client: stop the process instead.
    if (error.num() != ETERM) {
      std::fprintf(stderr,
                   "zap: the CURVE handler failed (%s); stopping the process "
                   "rather than serve unauthenticated clients\n",
                   error.what());
      std::abort();
    }
  }
}

}  // namespace luxrl::net
