// League client tests that need no server. The binary links league_client
// alone (no pool, service or server), so it also checks that the client
// target stands on its own.
#include "league/client.h"

#include <unistd.h>

#include <chrono>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/net/zmq_util.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/payoff.h"
#include "league/records.h"
#include "zmq.hpp"

namespace luxrl::league {
namespace {

TEST(LeagueClientTest, NoServerIsDeadlineExceededQuickly) {
  zmq::context_t context;
  // A port nobody listens on any more.
  std::string endpoint;
  {
    ASSERT_OK_AND_ASSIGN(
        net::Socket socket,
        net::Socket::Create(context, zmq::socket_type::router));
    ASSERT_OK_AND_ASSIGN(endpoint, socket.Bind("tcp://127.0.0.1:0"));
  }
  for (const std::string& target :
       {endpoint, absl::StrCat("inproc://nobody_", getpid())}) {
    SCOPED_TRACE(target);
    ClientOptions options;
    options.endpoint = target;
    options.timeout_ms = 100;
    ASSERT_OK_AND_ASSIGN(auto client, LeagueClient::Connect(context, options));
    const auto start = std::chrono::steady_clock::now();
    EXPECT_THAT(client->ListPool(),
                StatusIs(absl::StatusCode::kDeadlineExceeded));
    EXPECT_THAT(client->Stats(), StatusIs(absl::StatusCode::kDeadlineExceeded));
    EXPECT_THAT(client->Report({Report{0, 1, Outcome::kWin}}),
                StatusIs(absl::StatusCode::kDeadlineExceeded));
    EXPECT_THAT(client->GetCheckpoint(0),
                StatusIs(absl::StatusCode::kDeadlineExceeded));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    // The contract is "never hangs", not a tight figure: a loaded machine
    // may take far longer than 4 x 100 ms.
    EXPECT_LT(seconds, 10.0);
  }
}

TEST(LeagueClientTest, BadClientOptions) {
  zmq::context_t context;
  ClientOptions options;
  options.endpoint = "tcp://127.0.0.1:1";
  options.timeout_ms = 0;
  EXPECT_THAT(LeagueClient::Connect(context, options),
              StatusIs(absl::StatusCode::kInvalidArgument));
  options.timeout_ms = 100;
  options.endpoint = "nonsense";
  EXPECT_THAT(LeagueClient::Connect(context, options),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace luxrl::league
