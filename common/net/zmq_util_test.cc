#include "common/net/zmq_util.h"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <iostream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::net {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

TEST(EndpointTest, ParsesTheThreeTransports) {
  ASSERT_OK_AND_ASSIGN(Endpoint tcp, ParseEndpoint("tcp://127.0.0.1:5557"));
  EXPECT_EQ(tcp.transport, "tcp");
  EXPECT_EQ(tcp.host, "127.0.0.1");
  EXPECT_EQ(tcp.port, "5557");
  EXPECT_TRUE(IsLoopback(tcp));
  for (const char* loopback : {"tcp://127.0.0.2:1", "tcp://127.1.2.3:1"}) {
    EXPECT_TRUE(IsLoopback(*ParseEndpoint(loopback))) << loopback;
  }
  for (const char* other : {"tcp://128.0.0.1:1", "tcp://127.0.0.256:1",
                            "tcp://127.0.0:1", "tcp://127.example.com:1"}) {
    absl::StatusOr<Endpoint> e = ParseEndpoint(other);
    ASSERT_TRUE(e.ok()) << other;
    EXPECT_FALSE(IsLoopback(*e)) << other;
  }
  ASSERT_OK_AND_ASSIGN(Endpoint any, ParseEndpoint("tcp://*:*"));
  EXPECT_FALSE(IsLoopback(any));
  ASSERT_OK_AND_ASSIGN(Endpoint inproc, ParseEndpoint("inproc://league"));
  EXPECT_TRUE(IsLoopback(inproc));
  ASSERT_OK_AND_ASSIGN(Endpoint ipc, ParseEndpoint("ipc:///tmp/x.sock"));
  EXPECT_EQ(ipc.address, "/tmp/x.sock");
}

TEST(EndpointTest, RejectsMalformedEndpoints) {
  for (const char* bad : {"", "127.0.0.1:5", "udp://a:1", "tcp://", "tcp://a",
                          "tcp://a:", "tcp://:5", "tcp://a:70000", "tcp://a:-1",
                          "tcp://a:x", "inproc://"}) {
    EXPECT_THAT(ParseEndpoint(bad),
                StatusIs(absl::StatusCode::kInvalidArgument))
        << bad;
  }
}

TEST(EndpointTest, BindingPublicInterfacesNeedsTheFlag) {
  EXPECT_OK(CheckBindEndpoint("tcp://127.0.0.1:0", false, false));
  EXPECT_OK(CheckBindEndpoint("tcp://localhost:0", false, false));
  EXPECT_OK(CheckBindEndpoint("inproc://x", false, false));
  EXPECT_THAT(CheckBindEndpoint("tcp://*:5557", false, /*curve=*/true),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("--allow_public_bind")));
  EXPECT_THAT(CheckBindEndpoint("tcp://0.0.0.0:5557", false, true),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_OK(CheckBindEndpoint("tcp://*:5557", true, true));
}

TEST(SocketTest, BindReportsTheEphemeralPort) {
  zmq::context_t context;
  ASSERT_OK_AND_ASSIGN(Socket socket,
                       Socket::Create(context, zmq::socket_type::router));
  ASSERT_OK_AND_ASSIGN(std::string endpoint, socket.Bind("tcp://127.0.0.1:0"));
  EXPECT_THAT(endpoint, StartsWith("tcp://127.0.0.1:"));
  EXPECT_NE(endpoint, "tcp://127.0.0.1:0");
  // The same port again is taken.
  ASSERT_OK_AND_ASSIGN(Socket other,
                       Socket::Create(context, zmq::socket_type::router));
  EXPECT_THAT(other.Bind(endpoint), StatusIs(absl::StatusCode::kUnavailable));
  EXPECT_THAT(other.Bind("bogus"),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(SocketTest, ReceiveTimesOutWithDeadlineExceeded) {
  zmq::context_t context;
  ASSERT_OK_AND_ASSIGN(Socket socket,
                       Socket::Create(context, zmq::socket_type::router));
  ASSERT_OK(socket.Bind("inproc://empty").status());
  EXPECT_THAT(socket.Receive(0), StatusIs(absl::StatusCode::kDeadlineExceeded));
}

// A ROUTER that echoes one request per call of ServeOne, uppercased.
void ServeOne(Socket& router) {
  absl::StatusOr<Frames> frames = router.Receive(-1);
  ASSERT_OK(frames.status());
  ASSERT_EQ(frames->size(), 3u);
  std::string payload(FrameView((*frames)[2]));
  for (char& c : payload) c = static_cast<char>(std::toupper(c));
  ASSERT_OK(router.SendStrings({FrameView((*frames)[0]), "", payload}));
}

// Whether this machine has an IPv6 loopback interface to bind.
bool HasIpv6Loopback() {
  const int fd = socket(AF_INET6, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in6 addr{};
  addr.sin6_family = AF_INET6;
  addr.sin6_addr = in6addr_loopback;
  const bool ok =
      bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  return ok;
}

// Every host name the loopback check accepts can be bound and served:
// ZeroMQ alone failed them with "No such device" (it binds no host names,
// and IPv6 addresses only with ZMQ_IPV6).
TEST(SocketTest, EveryLoopbackNameBindsAndServes) {
  std::vector<std::pair<std::string, std::string>> cases = {
      // endpoint, what the bound endpoint starts with
      {"tcp://localhost:0", "tcp://127.0.0.1:"},
      {"tcp://LocalHost:0", "tcp://127.0.0.1:"},
  };
  if (HasIpv6Loopback()) {
    cases.push_back({"tcp://[::1]:0", "tcp://[::1]:"});
    cases.push_back({"tcp://::1:0", "tcp://[::1]:"});
  } else {
    std::cerr << "no IPv6 loopback here: [::1] not tried\n";
  }
  for (const auto& [requested, bound_prefix] : cases) {
    SCOPED_TRACE(requested);
    ASSERT_OK(CheckBindEndpoint(requested, /*allow_public=*/false, false));
    zmq::context_t context;
    ASSERT_OK_AND_ASSIGN(Socket router,
                         Socket::Create(context, zmq::socket_type::router));
    ASSERT_OK_AND_ASSIGN(std::string bound, router.Bind(requested));
    EXPECT_THAT(bound, StartsWith(bound_prefix));
    // Clients reach it by the bound endpoint and, for localhost, by name.
    std::vector<std::string> targets = {bound};
    if (bound_prefix == "tcp://127.0.0.1:") {
      targets.push_back("tcp://localhost:" +
                        bound.substr(bound.rfind(':') + 1));
    }
    std::thread server([&] {
      for (size_t i = 0; i < targets.size(); ++i) ServeOne(router);
    });
    for (const std::string& target : targets) {
      ASSERT_OK_AND_ASSIGN(auto client,
                           DealerClient::Create(context, {target, 5000}));
      EXPECT_THAT(client->Call("hi"), IsOkAndHolds(std::string("HI")))
          << target;
    }
    server.join();
  }
}

TEST(DealerClientTest, CallsAndReceivesTheReply) {
  zmq::context_t context;
  ASSERT_OK_AND_ASSIGN(Socket router,
                       Socket::Create(context, zmq::socket_type::router));
  ASSERT_OK_AND_ASSIGN(std::string endpoint, router.Bind("tcp://127.0.0.1:0"));
  std::thread server([&] {
    ServeOne(router);
    ServeOne(router);
  });
  ASSERT_OK_AND_ASSIGN(auto client,
                       DealerClient::Create(context, {endpoint, 5000}));
  EXPECT_THAT(client->Call("hello"), IsOkAndHolds(std::string("HELLO")));
  EXPECT_THAT(client->Call(std::string(100000, 'a')),
              IsOkAndHolds(std::string(100000, 'A')));
  server.join();
}

TEST(DealerClientTest, NoServerIsADeadlineNotAHang) {
  zmq::context_t context;
  // Bind and close to get a port nobody listens on.
  std::string endpoint;
  {
    ASSERT_OK_AND_ASSIGN(Socket probe,
                         Socket::Create(context, zmq::socket_type::router));
    ASSERT_OK_AND_ASSIGN(endpoint, probe.Bind("tcp://127.0.0.1:0"));
  }
  ASSERT_OK_AND_ASSIGN(auto client,
                       DealerClient::Create(context, {endpoint, 50}));
  EXPECT_THAT(client->Call("x"), StatusIs(absl::StatusCode::kDeadlineExceeded,
                                          HasSubstr("is the server running")));
  EXPECT_THAT(DealerClient::Create(context, {endpoint, 0}),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(DealerClient::Create(context, {"nowhere", 10}),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(DealerClientTest, ALateReplyIsNotTakenForTheNextAnswer) {
  zmq::context_t context;
  ASSERT_OK_AND_ASSIGN(Socket router,
                       Socket::Create(context, zmq::socket_type::router));
  ASSERT_OK_AND_ASSIGN(std::string endpoint, router.Bind("inproc://late"));
  ASSERT_OK_AND_ASSIGN(auto client,
                       DealerClient::Create(context, {endpoint, 50}));
  // Nobody answers the first call in time.
  EXPECT_THAT(client->Call("first"),
              StatusIs(absl::StatusCode::kDeadlineExceeded));
  // The server now answers it late, then the second call.
  ServeOne(router);
  std::thread server([&] { ServeOne(router); });
  client = nullptr;  // the late reply went to the abandoned socket
  ASSERT_OK_AND_ASSIGN(client, DealerClient::Create(context, {endpoint, 5000}));
  EXPECT_THAT(client->Call("second"), IsOkAndHolds(std::string("SECOND")));
  server.join();
}

TEST(SocketTest, OversizedMessagesAreDroppedByTheTransport) {
  zmq::context_t context;
  SocketOptions options;
  options.max_message_bytes = 1000;
  ASSERT_OK_AND_ASSIGN(
      Socket router,
      Socket::Create(context, zmq::socket_type::router, options));
  ASSERT_OK_AND_ASSIGN(std::string endpoint, router.Bind("tcp://127.0.0.1:0"));
  ASSERT_OK_AND_ASSIGN(auto big,
                       DealerClient::Create(context, {endpoint, 100}));
  EXPECT_THAT(big->Call(std::string(5000, 'x')),
              StatusIs(absl::StatusCode::kDeadlineExceeded));
  ASSERT_OK_AND_ASSIGN(auto small,
                       DealerClient::Create(context, {endpoint, 5000}));
  std::thread server([&] { ServeOne(router); });
  EXPECT_THAT(small->Call("ok"), IsOkAndHolds(std::string("OK")));
  server.join();
}

}  // namespace
}  // namespace luxrl::net
