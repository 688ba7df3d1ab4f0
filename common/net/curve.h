// ZeroMQ CURVE for a run: the key files deploy/keys.sh writes, and the ZAP
// handler that lets only the run's clients in.
//
// A run has one key directory (deploy/keys.sh RUN_DIR makes RUN_DIR/keys):
//   server.key  the servers' pair (league server, learner sockets)
//   server.pub  the servers' public key alone (for hosts that only connect)
//   client.key  the clients' pair (actors, learner as a league client, ...)
// lines "public Z85" and "secret Z85" (server.pub: public only), mode 0600
// in a 0700 folder. A folder without server.key can connect, not serve.
// A server socket takes the server pair and admits a peer only when it
// proves the client secret (CURVE handshake + ZAP check of the client's
// public key); a client socket takes the client pair and the server's public
// key, so it talks only to the run's servers. Traffic is encrypted.
//
// Thread-safety: CurveKeys is immutable once loaded; ZapHandler::Acquire is
// thread-safe; a handler serves its context from a thread of its own.
#ifndef LUXRL_COMMON_NET_CURVE_H_
#define LUXRL_COMMON_NET_CURVE_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "zmq.hpp"

namespace luxrl::net {

struct CurveKeyPair {
  std::string public_z85;  // 40 characters
  std::string secret_z85;  // 40 characters
};

struct CurveKeys {
  CurveKeyPair server;  // secret_z85 empty: this host cannot serve
  CurveKeyPair client;
};

// The 32 bytes of a 40-character Z85 key (LoadCurveKeys checked that the
// keys it returns decode).
std::string Z85KeyToBinary(const std::string& z85);

// Writes a fresh server and client pair into `dir` (created 0700 if
// missing). AlreadyExists when key files are there (keys of a running run
// must not change under it); FailedPrecondition when libzmq lacks CURVE.
absl::Status WriteCurveKeys(const std::string& dir);

// Reads `dir`'s key files. NotFound / InvalidArgument naming the file for a
// missing or malformed one; PermissionDenied when a key file can be read by
// group or others (chmod 600 it).
absl::StatusOr<std::shared_ptr<const CurveKeys>> LoadCurveKeys(
    const std::string& dir);

// "" -> nullptr (no CURVE); otherwise LoadCurveKeys(dir).
absl::StatusOr<std::shared_ptr<const CurveKeys>> LoadCurveKeysIfSet(
    const std::string& dir);

// The ZAP handler (RFC 27) of one context: admits CURVE peers whose public
// key is the run's client key, refuses and counts the rest. Server sockets
// hold a reference; it stops when the last one is gone.
class ZapHandler {
 public:
  // The context's handler, started if there is none (binds
  // inproc://zeromq.zap.01). FailedPrecondition when the context already has
  // one for other keys.
  static absl::StatusOr<std::shared_ptr<ZapHandler>> Acquire(
      zmq::context_t& context, std::shared_ptr<const CurveKeys> keys);

  ~ZapHandler();
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;

  // Handshakes refused (the first few are logged).
  int64_t refused() const { return refused_.load(); }

 private:
  explicit ZapHandler(std::shared_ptr<const CurveKeys> keys)
      : keys_(std::move(keys)),
        client_public_binary_(Z85KeyToBinary(keys_->client.public_z85)) {}
  void Serve(zmq::socket_t socket);

  std::shared_ptr<const CurveKeys> keys_;
  std::string client_public_binary_;  // 32 bytes
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> refused_{0};
  std::thread thread_;
};

}  // namespace luxrl::net

#endif  // LUXRL_COMMON_NET_CURVE_H_
