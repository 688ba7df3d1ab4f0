#include "common/net/curve.h"

#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <utility>

#include "common/net/zmq_util.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::net {
namespace {

using ::testing::HasSubstr;

std::string FreshDir(const std::string& name) {
  const std::string dir =
      ::testing::TempDir() + "curve_" + name + "_" + std::to_string(::getpid());
  std::system(("rm -rf '" + dir + "'").c_str());
  return dir;
}

TEST(CurveKeysTest, WrittenOnceReadBackOwnerOnly) {
  const std::string dir = FreshDir("keys");
  ASSERT_OK(WriteCurveKeys(dir));
  ASSERT_OK_AND_ASSIGN(std::shared_ptr<const CurveKeys> keys,
                       LoadCurveKeys(dir));
  EXPECT_EQ(keys->server.public_z85.size(), 40u);
  EXPECT_NE(keys->server.public_z85, keys->client.public_z85);
  struct stat info;
  ASSERT_EQ(::stat((dir + "/server.key").c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0600u);
  ASSERT_EQ(::stat(dir.c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0700u);
  // Keys of a run never change under it.
  EXPECT_THAT(WriteCurveKeys(dir), StatusIs(absl::StatusCode::kAlreadyExists));

  ::chmod((dir + "/client.key").c_str(), 0644);
  EXPECT_THAT(LoadCurveKeys(dir), StatusIs(absl::StatusCode::kPermissionDenied,
                                           HasSubstr("chmod 600")));
  ::chmod((dir + "/client.key").c_str(), 0600);
  std::ofstream(dir + "/client.key") << "public abc\nsecret def\n";
  EXPECT_THAT(LoadCurveKeys(dir), StatusIs(absl::StatusCode::kInvalidArgument,
                                           HasSubstr("client.key")));
  EXPECT_THAT(LoadCurveKeys(dir + "/missing"),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("keys.sh")));
  EXPECT_THAT(LoadCurveKeysIfSet(""), IsOkAndHolds(nullptr));
}

// A host that only connects gets server.pub and client.key: it can be a
// client, not a server.
TEST(CurveKeysTest, WithoutServerKeyAHostOnlyConnects) {
  const std::string dir = FreshDir("client_only");
  ASSERT_OK(WriteCurveKeys(dir));
  ASSERT_OK_AND_ASSIGN(auto full, LoadCurveKeys(dir));
  ASSERT_EQ(::unlink((dir + "/server.key").c_str()), 0);
  ASSERT_OK_AND_ASSIGN(std::shared_ptr<const CurveKeys> keys,
                       LoadCurveKeys(dir));
  EXPECT_EQ(keys->server.public_z85, full->server.public_z85);
  EXPECT_TRUE(keys->server.secret_z85.empty());
  zmq::context_t context;
  SocketOptions options;
  options.curve = keys;
  ASSERT_OK_AND_ASSIGN(
      Socket socket,
      Socket::Create(context, zmq::socket_type::router, options));
  EXPECT_THAT(
      socket.Bind("tcp://127.0.0.1:0"),
      StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("server.pub")));
  EXPECT_OK(socket.Connect("tcp://127.0.0.1:5560"));
}

// Answers every request it is sent with its upper-case copy until told
// "stop", counting what it got.
struct UpperServer {
  explicit UpperServer(Socket& router) : router(router) {
    thread = std::thread([this] {
      while (true) {
        absl::StatusOr<Frames> request = this->router.Receive(5000);
        if (!request.ok()) return;
        ++received;
        std::string body(FrameView(request->back()));
        const bool stop = body == "stop";
        for (char& c : body) c = std::toupper(c);
        std::vector<std::string_view> reply;
        for (size_t i = 0; i + 1 < request->size(); ++i) {
          reply.push_back(FrameView((*request)[i]));
        }
        reply.push_back(body);
        (void)this->router.SendStrings(reply, 1000);
        if (stop) return;
      }
    });
  }
  Socket& router;
  std::thread thread;
  int received = 0;
};

TEST(CurveTest, OnlyTheRunsClientsGetThrough) {
  const std::string run_keys = FreshDir("run");
  const std::string other_keys = FreshDir("other");
  ASSERT_OK(WriteCurveKeys(run_keys));
  ASSERT_OK(WriteCurveKeys(other_keys));
  ASSERT_OK_AND_ASSIGN(auto keys, LoadCurveKeys(run_keys));
  ASSERT_OK_AND_ASSIGN(auto other, LoadCurveKeys(other_keys));
  // A client that knows the server's public key but has its own pair.
  auto impostor = std::make_shared<CurveKeys>(*other);
  impostor->server = keys->server;
  impostor->server.secret_z85.clear();

  zmq::context_t server_context;
  SocketOptions server_options;
  server_options.curve = keys;
  ASSERT_OK_AND_ASSIGN(
      Socket router,
      Socket::Create(server_context, zmq::socket_type::router, server_options));
  ASSERT_OK_AND_ASSIGN(std::string endpoint, router.Bind("tcp://127.0.0.1:0"));
  UpperServer server(router);

  zmq::context_t client_context;
  for (const auto& [name, client_keys] :
       std::vector<std::pair<std::string, std::shared_ptr<const CurveKeys>>>{
           {"plain", nullptr}, {"other run", other}, {"impostor", impostor}}) {
    DealerClient::Options options{endpoint, 300};
    options.curve = client_keys;
    ASSERT_OK_AND_ASSIGN(auto client,
                         DealerClient::Create(client_context, options));
    EXPECT_THAT(client->Call("secret?"),
                StatusIs(absl::StatusCode::kDeadlineExceeded))
        << name;
  }
  DealerClient::Options options{endpoint, 5000};
  options.curve = keys;
  ASSERT_OK_AND_ASSIGN(auto client,
                       DealerClient::Create(client_context, options));
  EXPECT_THAT(client->Call("hello"), IsOkAndHolds(std::string("HELLO")));
  EXPECT_THAT(client->Call("stop"), IsOkAndHolds(std::string("STOP")));
  server.thread.join();
  // Only the run's client reached the server; ZAP refused the impostor.
  EXPECT_EQ(server.received, 2);
}

TEST(CurveTest, PlainTcpOffLoopbackIsRefused) {
  zmq::context_t context;
  ASSERT_OK_AND_ASSIGN(Socket plain,
                       Socket::Create(context, zmq::socket_type::router));
  EXPECT_THAT(plain.Bind("tcp://0.0.0.0:0"),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("deploy/keys.sh")));
  EXPECT_THAT(
      plain.Connect("tcp://10.11.12.13:5560"),
      StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("plain TCP")));
  EXPECT_OK(plain.Connect("tcp://127.0.0.1:5560"));
  EXPECT_THAT(CheckBindEndpoint("tcp://0.0.0.0:5560", /*allow_public=*/true,
                                /*curve=*/false),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("CURVE")));
  EXPECT_OK(CheckBindEndpoint("tcp://0.0.0.0:5560", /*allow_public=*/true,
                              /*curve=*/true));
}

}  // namespace
}  // namespace luxrl::net
