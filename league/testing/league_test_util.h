// Helpers shared by league's tests; test-only (links gtest).
//
// Contract:
//  - Call these from inside a running GoogleTest test: NewTestFolder reads the
//    current test's name, and ServerThread reports through EXPECT_*.
//  - NewTestFolder: a path under ::testing::TempDir() unique to this test,
//    `prefix`, `suffix` and process; removed if present, not created.
//  - ForwardingFs: forwards every call to util::PosixFileSystem(); subclasses
//    override what they intercept and reach the real one through real_.
//  - TrueSkillCases: the reference vectors, read once; empty when the file is
//    absent (guard with LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS()).
//  - ServerThread: a LeagueServer serving on its own thread until Stop().

#ifndef LUXRL_LEAGUE_TESTING_LEAGUE_TEST_UTIL_H_
#define LUXRL_LEAGUE_TESTING_LEAGUE_TEST_UTIL_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/file_system.h"
#include "common/util/testing/shared_data.h"
#include "gtest/gtest.h"
#include "league/league.h"
#include "common/util/testing/file_systems.h"
#include "league/server.h"
#include "league/service.h"
#include "league/trueskill.h"
#include "nlohmann/json.hpp"
#include "zmq.hpp"

namespace luxrl::league::testing {

// ---------------------------------------------------------------------------
// Temp folders.
// ---------------------------------------------------------------------------

// <TempDir>/<prefix>_<suite>_<test><suffix>_<pid>, removed if it exists.
std::string NewTestFolder(const std::string& prefix,
                          const std::string& suffix = "");

// ---------------------------------------------------------------------------
// File systems.
// ---------------------------------------------------------------------------

// The real file system; tests override the calls they intercept.
using ForwardingFs = util::testing::ForwardingFileSystem;

// ---------------------------------------------------------------------------
// TrueSkill reference vectors.
// ---------------------------------------------------------------------------

// $LUXRL_SHARED_DIR (else the configured shared folder)
// /conformance/trueskill/trueskill-public.jsonl.
std::string TrueSkillVectorPath();

// All cases, or an empty vector when the file is absent.
const std::vector<nlohmann::json>& TrueSkillCases();

// The cases whose "kind" is `kind`, in file order.
std::vector<const nlohmann::json*> TrueSkillCasesOfKind(
    const std::string& kind);

// The environment / rating in a case's JSON object.
TrueSkillEnv EnvOf(const nlohmann::json& j);
Rating RatingOf(const nlohmann::json& j);

// Skips the current test when the reference vectors are absent (fails it
// with LUXRL_REQUIRE_SHARED=1, common/util/testing/shared_data.h).
#define LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS()                               \
  LUXRL_SKIP_OR_FAIL_IF(::luxrl::league::testing::TrueSkillCases().empty(), \
                        "TrueSkill reference vectors not found at " +       \
                            ::luxrl::league::testing::TrueSkillVectorPath())

// ---------------------------------------------------------------------------
// Servers.
// ---------------------------------------------------------------------------

// A LeagueServer serving on its own thread until Stop(); the destructor
// stops it and expects Serve() to have returned OK.
class ServerThread {
 public:
  ServerThread() = default;
  ~ServerThread();
  ServerThread(const ServerThread&) = delete;
  ServerThread& operator=(const ServerThread&) = delete;

  // Creates the server on `league` and starts serving.
  absl::Status Start(League* league, const ServerOptions& options,
                     zmq::context_t& context);

  // Stops and joins; the status Serve() returned.
  absl::Status Stop();

  const std::string& endpoint() const { return server_->endpoint(); }
  // Only after Stop().
  const LeagueService& service() const { return server_->service(); }

 private:
  std::unique_ptr<LeagueServer> server_;
  std::thread thread_;
  absl::Status status_;
};

}  // namespace luxrl::league::testing

#endif  // LUXRL_LEAGUE_TESTING_LEAGUE_TEST_UTIL_H_
