#include "league/anchors.h"

#include "gtest/gtest.h"

namespace luxrl::league {
namespace {

TEST(ScriptedAnchorsTest, PlayerIdsRoundTripAndRatingsFollowStrength) {
  EXPECT_EQ(ScriptedAnchorPlayerId("ice_miner"), "scripted:ice_miner");
  EXPECT_EQ(ScriptedAgentOfPlayerId("scripted:ice_miner"), "ice_miner");
  EXPECT_EQ(ScriptedAgentOfPlayerId("scripted:"), std::nullopt);
  EXPECT_EQ(ScriptedAgentOfPlayerId("main"), std::nullopt);
  EXPECT_EQ(ScriptedAgentOfPlayerId("scripte"), std::nullopt);
  EXPECT_EQ(ScriptedAnchorRating("idle").mu, ScriptedAnchorRating("random").mu);
  EXPECT_LT(ScriptedAnchorRating("random").mu,
            ScriptedAnchorRating("ice_miner").mu);
  EXPECT_LT(ScriptedAnchorRating("ice_miner").mu,
            ScriptedAnchorRating("lichen_grower").mu);
  EXPECT_EQ(ScriptedAnchorRating("ice_miner").sigma, 1.0);
  EXPECT_EQ(ScriptedAnchorRating("unknown").mu, Rating().mu);
}

}  // namespace
}  // namespace luxrl::league
