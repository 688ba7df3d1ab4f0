#include "common/lux/mapgen.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/lux/map_corpus.h"
#include "common/lux/numpy_random.h"
#include "common/lux/simplex_noise.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/shared_data.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::testing::ElementsAre;

std::string MapsFile() {
  return shared_data::SharedPath("conformance/lux/maps-public.jsonl.gz");
}

// shared/conformance/lux/README.md, section 8: seeds 0..199.
constexpr int kCorpusMaps = 200;

TEST(NumpyRandomStateTest, MatchesNumpyLegacyRandomState) {
  // np.random.RandomState(0).randint(0, 10, 5) and RandomState(42).randint(0,
  // 100).
  NumpyRandomState zero(0);
  std::vector<int64_t> draws;
  for (int i = 0; i < 5; ++i) draws.push_back(zero.RandInt(0, 10));
  EXPECT_THAT(draws, ElementsAre(5, 0, 3, 3, 7));
  NumpyRandomState answer(42);
  EXPECT_EQ(answer.RandInt(0, 100), 51);
  // RandomState(0).randint(0, 2**32 - 1, dtype=int64): the first MT19937
  // output.
  NumpyRandomState board(0);
  EXPECT_EQ(board.RandInt(0, 0xFFFFFFFFLL), 2357136044);
  NumpyRandomState single(7);
  EXPECT_EQ(single.RandInt(5, 6), 5);  // a one-value range draws nothing
  EXPECT_EQ(single.NextUint32(), NumpyRandomState(7).NextUint32());
}

TEST(SimplexNoiseTest, RangeAndNormalisation) {
  for (float x = -3; x < 3; x += 0.37f) {
    for (float y = -3; y < 3; y += 0.41f) {
      const float v = SimplexFbm2(x, y, 3);
      EXPECT_LE(std::fabs(v), 1.0f);
    }
  }
  EXPECT_EQ(SimplexNoise2(0, 0),
            0.0f);  // every corner contribution vanishes at the origin
  const std::vector<float> field =
      SymmetricNoiseField(48, Symmetry::kHorizontal, 0);
  ASSERT_EQ(field.size(), 48u * 48u);
  EXPECT_EQ(*std::min_element(field.begin(), field.end()), 0.0f);
  EXPECT_EQ(*std::max_element(field.begin(), field.end()), 1.0f);
  // Horizontal symmetry mirrors rows; vertical mirrors columns.
  for (int c = 0; c < 48; ++c) EXPECT_EQ(field[3 * 48 + c], field[44 * 48 + c]);
  const std::vector<float> v =
      SymmetricNoiseField(48, Symmetry::kVertical, 100);
  for (int r = 0; r < 48; ++r) EXPECT_EQ(v[r * 48 + 5], v[r * 48 + 42]);
}

TEST(MapgenTest, RejectsSeedsNumpyRefuses) {
  EXPECT_THAT(GenerateMap(EnvConfig{}, -1),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(GenerateMap(EnvConfig{}, int64_t{1} << 32),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_OK(GenerateMap(EnvConfig{}, 0xFFFFFFFFLL).status());
}

TEST(MapgenTest, BoardsAreWellFormedAndDeterministic) {
  const EnvConfig config;
  int types[2] = {0, 0};
  for (int64_t seed = 1000; seed < 1040; ++seed) {
    ASSERT_OK_AND_ASSIGN(GeneratedMap m, GenerateMap(config, seed));
    ASSERT_OK_AND_ASSIGN(GeneratedMap again, GenerateMap(config, seed));
    EXPECT_EQ(m.board.rubble, again.board.rubble);
    EXPECT_EQ(m.board.ice, again.board.ice);
    const Board& b = m.board;
    EXPECT_GE(b.factories_per_team, config.min_factories);
    EXPECT_LE(b.factories_per_team, config.max_factories);
    int spawns = 0;
    for (int i = 0; i < b.NumCells(); ++i) {
      EXPECT_GE(b.rubble[i], 0);
      EXPECT_LE(b.rubble[i], 100);
      EXPECT_FALSE(b.ice[i] && b.ore[i]);
      spawns += b.valid_spawns_mask[i];
    }
    EXPECT_GT(spawns, 100);
    types[static_cast<int>(m.map_type)] += 1;
  }
  EXPECT_GT(types[0], 0);
  EXPECT_GT(types[1], 0);
}

TEST(MapgenTest, ResetGameStartsAtTheBidStep) {
  ASSERT_OK_AND_ASSIGN(Game game, ResetGame(EnvConfig{}, 12));
  EXPECT_EQ(game.phase(), Phase::kBid);
  ASSERT_OK_AND_ASSIGN(GeneratedMap m, GenerateMap(EnvConfig{}, 12));
  EXPECT_EQ(game.state().board.rubble, m.board.rubble);
  EXPECT_EQ(game.state().board.factories_per_team, m.board.factories_per_team);
}

// Every seed of the map corpus recorded with the official engine.
TEST(MapgenTest, MatchesTheOfficialMapCorpus) {
  LUXRL_SKIP_OR_FAIL_IF_MISSING(MapsFile(), "map corpus");
  ASSERT_OK_AND_ASSIGN(const std::vector<MapRecord> records,
                       ReadMapCorpus(MapsFile()));
  EXPECT_EQ(static_cast<int>(records.size()), kCorpusMaps)
      << MapsFile() << " is incomplete";
  int exact = 0;
  for (const MapRecord& record : records) {
    ASSERT_OK_AND_ASSIGN(GeneratedMap m, GenerateMap(EnvConfig{}, record.seed));
    const std::string difference = MapDifference(record, m);
    EXPECT_EQ(difference, "")
        << "seed " << record.seed << " (" << MapTypeName(m.map_type) << ")";
    exact += difference.empty();
  }
  EXPECT_EQ(exact, static_cast<int>(records.size()));
}

}  // namespace
}  // namespace luxrl::lux
