#include "league/testing/league_test_util.h"

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/shared_data.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace luxrl::league::testing {

std::string NewTestFolder(const std::string& prefix,
                          const std::string& suffix) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string path = absl::StrCat(
      ::testing::TempDir(), "/", prefix, "_", info->test_suite_name(), "_",
      info->name(), suffix, "_", static_cast<int64_t>(getpid()));
  std::filesystem::remove_all(path);
  return path;
}

// ---------------------------------------------------------------------------
// ForwardingFs
// ---------------------------------------------------------------------------


// ---------------------------------------------------------------------------
// TrueSkill reference vectors
// ---------------------------------------------------------------------------

std::string TrueSkillVectorPath() {
  return ::luxrl::shared_data::SharedPath(
      "conformance/trueskill/trueskill-public.jsonl");
}

const std::vector<nlohmann::json>& TrueSkillCases() {
  static const std::vector<nlohmann::json>* cases = [] {
    auto* v = new std::vector<nlohmann::json>();
    std::ifstream in(TrueSkillVectorPath());
    std::string line;
    while (std::getline(in, line)) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      v->push_back(nlohmann::json::parse(line));
    }
    return v;
  }();
  return *cases;
}

std::vector<const nlohmann::json*> TrueSkillCasesOfKind(
    const std::string& kind) {
  std::vector<const nlohmann::json*> out;
  for (const auto& c : TrueSkillCases()) {
    if (c.at("kind").get<std::string>() == kind) out.push_back(&c);
  }
  return out;
}

TrueSkillEnv EnvOf(const nlohmann::json& j) {
  TrueSkillEnv env;
  env.mu = j.at("mu").get<double>();
  env.sigma = j.at("sigma").get<double>();
  env.beta = j.at("beta").get<double>();
  env.tau = j.at("tau").get<double>();
  env.draw_probability = j.at("draw_probability").get<double>();
  return env;
}

Rating RatingOf(const nlohmann::json& j) {
  return {j.at("mu").get<double>(), j.at("sigma").get<double>()};
}

// ---------------------------------------------------------------------------
// ServerThread
// ---------------------------------------------------------------------------

ServerThread::~ServerThread() { EXPECT_OK(Stop()); }

absl::Status ServerThread::Start(League* league, const ServerOptions& options,
                                 zmq::context_t& context) {
  absl::StatusOr<std::unique_ptr<LeagueServer>> server =
      LeagueServer::Create(league, options, context);
  if (!server.ok()) return server.status();
  server_ = *std::move(server);
  thread_ = std::thread([this] { status_ = server_->Serve(); });
  return absl::OkStatus();
}

absl::Status ServerThread::Stop() {
  if (thread_.joinable()) {
    server_->Stop();
    thread_.join();
  }
  return status_;
}

}  // namespace luxrl::league::testing
