#include "common/lux/game_codec.h"

#include <cstdint>
#include <random>
#include <string>

#include "common/lux/testing/random_game.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::luxrl::StatusIs;
using ::testing::HasSubstr;

JointAction RandomJoint(const Game& game, std::mt19937_64& rng) {
  JointAction joint;
  for (int p = 0; p < kNumPlayers; ++p) {
    joint[p] = testing::RandomPlayerAction(game, p, rng);
  }
  return joint;
}

// A random game on a random board, `steps` steps in (or finished).
Game PlayedGame(uint64_t seed, int steps) {
  const EnvConfig config;
  Game game = *Game::FromBoard(config, testing::RandomBoard(config, seed));
  std::mt19937_64 rng(seed);
  for (int step = 0; step < steps && !game.done(); ++step) {
    game.Step(RandomJoint(game, rng));
  }
  return game;
}

// A snapshot taken at any step of a random game decodes to a game that then
// plays exactly as the original under the same actions: the property lockstep
// replay needs.
TEST(GameCodecTest, DecodedGamesReplayIdentically) {
  const EnvConfig config;
  int snapshots = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    SCOPED_TRACE(seed);
    absl::StatusOr<Game> start =
        Game::FromBoard(config, testing::RandomBoard(config, seed));
    ASSERT_OK(start.status());
    Game game = *start;
    std::mt19937_64 rng(seed);
    for (int step = 0; step < 400 && !game.done(); ++step) {
      if (step % 37 == 5) {
        const std::string snapshot = EncodeGame(game);
        ASSERT_OK_AND_ASSIGN(Game copy, DecodeGame(snapshot, config));
        ++snapshots;
        EXPECT_EQ(GameHash(copy), GameHash(game));
        EXPECT_EQ(testing::StateHash(copy.state()),
                  testing::StateHash(game.state()));
        // Play both on with the same actions.
        std::mt19937_64 fork_rng = rng;
        Game original = game;
        for (int k = 0; k < 25 && !original.done(); ++k) {
          const JointAction joint = RandomJoint(original, fork_rng);
          original.Step(joint);
          copy.Step(joint);
          ASSERT_EQ(testing::StateHash(copy.state()),
                    testing::StateHash(original.state()))
              << "step " << step << " + " << k;
          ASSERT_EQ(copy.done(), original.done());
        }
      }
      game.Step(RandomJoint(game, rng));
    }
  }
  EXPECT_GT(snapshots, 30);
}

TEST(GameCodecTest, SnapshotsAreSmall) {
  const std::string snapshot = EncodeGame(PlayedGame(7, 200));
  // 2.5 KB when measured. Seven 48x48 layers are 64 KB as int32; the encoding is varints, then
  // zlib.
  EXPECT_LT(snapshot.size(), 16u * 1024) << snapshot.size();
}

TEST(GameCodecTest, DamageAndMismatchesAreErrors) {
  const EnvConfig config;
  const std::string snapshot = EncodeGame(PlayedGame(3, 60));
  ASSERT_OK(DecodeGame(snapshot, config).status());

  EXPECT_THAT(DecodeGame("", config), StatusIs(absl::StatusCode::kDataLoss));
  EXPECT_THAT(DecodeGame(snapshot.substr(0, snapshot.size() / 2), config),
              StatusIs(absl::StatusCode::kDataLoss));
  for (size_t at : {snapshot.size() / 3, snapshot.size() - 2}) {
    std::string damaged = snapshot;
    damaged[at] ^= 0x5a;
    EXPECT_THAT(DecodeGame(damaged, config),
                StatusIs(absl::StatusCode::kDataLoss))
        << at;
  }
  EXPECT_THAT(DecodeGame(std::string(100, '\x7f'), config),
              StatusIs(absl::StatusCode::kDataLoss));
  EnvConfig other = config;
  other.max_episode_length += 1;
  EXPECT_THAT(DecodeGame(snapshot, other),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("another EnvConfig")));
  EXPECT_NE(EnvConfigHash(other), EnvConfigHash(config));
}

}  // namespace
}  // namespace luxrl::lux
