#include "common/rl/choice_codec.h"

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "common/rl/batched_env.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using ::luxrl::StatusIs;

TEST(ChoiceCodecTest, EveryRobotChoiceHasOneIndex) {
  for (int i = 0; i < 1440; ++i) {
    const RobotChoice c = RobotChoiceFromIndex(i);
    EXPECT_EQ(RobotChoiceIndex(c), i);
    EXPECT_LT(c.type, kRobotActionTypes);
    EXPECT_LT(c.move_direction, kMoveDirections);
    EXPECT_LT(c.transfer_direction, kTransferDirections);
    EXPECT_LT(c.amount, kTransferAmounts);
    EXPECT_LT(c.resource, kTransferResources);
  }
}

RobotChoice RandomChoice(std::mt19937_64& rng) {
  return RobotChoiceFromIndex(static_cast<int>(rng() % 1440));
}

// Random choices over played games: what is read back equals what was
// written on every cell that holds a robot or factory of that player, and
// the stream is 11 bits per robot plus 2 per factory.
TEST(ChoiceCodecTest, RoundTripsOverPlayedGames) {
  BatchedEnvConfig config;
  config.num_envs = 2;
  config.seed = 5;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<BatchedEnv> env,
                       BatchedEnv::Create(config));
  const Spec& spec = env->spec();
  const int cells = spec.num_cells();
  BatchedStep step;
  ASSERT_OK(env->Reset({}, step));
  std::mt19937_64 rng(5);
  std::vector<RobotChoice> robot(2 * 2 * cells), read_robot(cells);
  std::vector<int8_t> factory(2 * 2 * cells), read_factory(cells);
  int64_t robots_seen = 0;
  for (int t = 0; t < 200; ++t) {
    for (RobotChoice& c : robot) c = RandomChoice(rng);
    for (int8_t& f : factory) f = static_cast<int8_t>(rng() % kFactoryActions);
    ChoiceWriter writer;
    int64_t expected_bits = 0;
    for (int e = 0; e < 2; ++e) {
      for (int p = 0; p < 2; ++p) {
        const size_t at = static_cast<size_t>(e * 2 + p) * cells;
        writer.Add(env->game(e), p, spec, &robot[at], &factory[at]);
        expected_bits +=
            kRobotChoiceBits * env->game(e).state().units[p].size() +
            kFactoryChoiceBits * env->game(e).state().factories[p].size();
        robots_seen +=
            static_cast<int64_t>(env->game(e).state().units[p].size());
      }
    }
    EXPECT_EQ(writer.bits(), expected_bits);
    const std::string bytes = writer.Finish();
    EXPECT_EQ(static_cast<int64_t>(bytes.size()), (expected_bits + 7) / 8);
    ChoiceReader reader(bytes);
    for (int e = 0; e < 2; ++e) {
      for (int p = 0; p < 2; ++p) {
        const size_t at = static_cast<size_t>(e * 2 + p) * cells;
        const lux::State& s = env->game(e).state();
        ASSERT_OK(reader.Read(env->game(e), p, spec, read_robot.data(),
                              read_factory.data()));
        for (const lux::Unit& u : s.units[p]) {
          const int cell = spec.Cell(u.pos.x, u.pos.y);
          ASSERT_EQ(read_robot[cell], robot[at + cell]) << "t " << t;
        }
        for (const lux::Factory& f : s.factories[p]) {
          const int cell = spec.Cell(f.pos.x, f.pos.y);
          ASSERT_EQ(read_factory[cell], factory[at + cell]) << "t " << t;
        }
      }
    }
    ASSERT_OK(reader.Finish());
    ASSERT_OK(env->Step(robot, factory, step));
  }
  EXPECT_GT(robots_seen, 100);  // the games had robots to encode
}

TEST(ChoiceCodecTest, ShortOrLongStreamsAreDataLoss) {
  BatchedEnvConfig config;
  config.num_envs = 1;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<BatchedEnv> env,
                       BatchedEnv::Create(config));
  BatchedStep step;
  ASSERT_OK(env->Reset({}, step));
  const Spec& spec = env->spec();
  std::vector<RobotChoice> robot(spec.num_cells());
  std::vector<int8_t> factory(spec.num_cells(), kFactoryBuildHeavy);
  ChoiceWriter writer;
  writer.Add(env->game(0), 0, spec, robot.data(), factory.data());
  const std::string bytes = writer.Finish();
  ASSERT_FALSE(bytes.empty());  // factories, no robots yet

  ChoiceReader short_reader(bytes.substr(0, bytes.size() - 1));
  EXPECT_THAT(short_reader.Read(env->game(0), 0, spec, robot.data(),
                                factory.data()),
              StatusIs(absl::StatusCode::kDataLoss));
  ChoiceReader long_reader(bytes + std::string(1, '\0'));
  ASSERT_OK(long_reader.Read(env->game(0), 0, spec, robot.data(),
                             factory.data()));
  EXPECT_THAT(long_reader.Finish(), StatusIs(absl::StatusCode::kDataLoss));
}

}  // namespace
}  // namespace luxrl::rl
