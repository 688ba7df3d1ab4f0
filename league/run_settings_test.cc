#include "league/run_settings.h"

#include <vector>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/payoff.h"
#include "league/records.h"
#include "league/trueskill.h"

namespace luxrl::league {
namespace {

using ::testing::HasSubstr;

// Every default of the run config's league section is the library's, to the
// bit: a league made by train_local and one served by league_server with
// default settings must compare equal (LeagueConfig::operator== is exact).
TEST(LeagueRunSettingsTest, DefaultsAreTheLibrarys) {
  ASSERT_OK_AND_ASSIGN(LeagueRunSettings s,
                       LeagueSettingsOf(proto::RunConfig()));
  const TrueSkillEnv library;
  EXPECT_EQ(s.league.trueskill.mu, library.mu);
  EXPECT_EQ(s.league.trueskill.sigma, library.sigma);
  EXPECT_EQ(s.league.trueskill.beta, library.beta);
  EXPECT_EQ(s.league.trueskill.tau, library.tau);
  EXPECT_EQ(s.league.trueskill.draw_probability, library.draw_probability);
  EXPECT_EQ(s.league.payoff_decay, PayoffTable::kDefaultDecay);
  LeagueConfig expected;
  expected.pool_limit = 5;  // self_play.pool_size, the paper's
  EXPECT_EQ(s.league, expected);
  EXPECT_EQ(s.endpoint, kDefaultLeagueEndpoint);
  EXPECT_EQ(s.seed, 0u);
  ASSERT_EQ(s.default_sampler.mixture.size(), 1u);
  EXPECT_EQ(s.default_sampler.mixture[0].mode, SamplingMode::kPaper);
  // The old league_server default of tau, 25 / 300, is another double.
  EXPECT_NE(s.league.trueskill.tau, 25.0 / 300.0);
}

TEST(LeagueRunSettingsTest, FieldsMapAndBadValuesAreNamed) {
  proto::RunConfig c;
  c.mutable_self_play()->set_pool_size(9);
  c.mutable_self_play()->set_eviction("lowest_rating");
  c.mutable_self_play()->set_mixture("0.5:uniform,0.5:pfsp_hard");
  c.mutable_league()->set_trueskill_tau(0.5);
  c.mutable_league()->set_payoff_decay(0.9);
  c.mutable_league()->set_endpoint("tcp://127.0.0.1:0");
  c.mutable_league()->set_seed(7);
  ASSERT_OK_AND_ASSIGN(LeagueRunSettings s, LeagueSettingsOf(c));
  EXPECT_EQ(s.league.pool_limit, 9);
  EXPECT_EQ(s.league.eviction, Eviction::kLowestRating);
  EXPECT_EQ(s.league.trueskill.tau, 0.5);
  EXPECT_EQ(s.league.payoff_decay, 0.9);
  EXPECT_EQ(s.default_sampler.mixture.size(), 2u);
  EXPECT_EQ(s.endpoint, "tcp://127.0.0.1:0");
  EXPECT_EQ(s.seed, 7u);

  const auto bad = [](auto set) {
    proto::RunConfig b;
    set(b);
    return LeagueSettingsOf(b).status();
  };
  EXPECT_THAT(
      bad([](proto::RunConfig& b) { b.mutable_self_play()->set_pool_size(0); }),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("self_play.pool_size")));
  EXPECT_THAT(bad([](proto::RunConfig& b) {
                b.mutable_self_play()->set_eviction("oldest");
              }),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("self_play.eviction")));
  EXPECT_THAT(bad([](proto::RunConfig& b) {
                b.mutable_self_play()->set_mixture("1:nonsense");
              }),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("self_play.mixture")));
  EXPECT_THAT(bad([](proto::RunConfig& b) {
                b.mutable_league()->set_trueskill_sigma(-1);
              }),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(
      bad([](proto::RunConfig& b) { b.mutable_league()->set_payoff_decay(0); }),
      StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(
      bad([](proto::RunConfig& b) { b.mutable_league()->set_endpoint(""); }),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("league.endpoint")));
}

}  // namespace
}  // namespace luxrl::league
