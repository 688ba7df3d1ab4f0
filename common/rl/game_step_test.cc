#include "common/rl/game_step.h"

#include <cstdint>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "common/lux/game_codec.h"
#include "common/rl/batched_env.h"
#include "common/rl/choice_codec.h"
#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

// Lockstep replay: a snapshot of one of BatchedEnv's games plus both sides'
// choices, packed as on the wire, replayed by a GameStepper, give bit for bit
// the planes, masks, rewards and dones the BatchedEnv produced, until the
// game ends.
TEST(GameStepperTest, ReplayOfASnapshotEqualsTheBatchedEnv) {
  BatchedEnvConfig config;
  config.num_envs = 2;
  config.seed = 11;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<BatchedEnv> env,
                       BatchedEnv::Create(config));
  const Spec& spec = env->spec();
  const int cells = spec.num_cells();
  const GameStepOptions options{config.decode, config.masks, config.curriculum};
  BatchedStep step;
  ASSERT_OK(env->Reset({}, step));
  std::mt19937_64 rng(11);
  std::vector<RobotChoice> robot(2 * 2 * cells);
  std::vector<int8_t> factory(2 * 2 * cells);
  auto random_choices = [&] {
    for (RobotChoice& c : robot) {
      c = RobotChoiceFromIndex(static_cast<int>(rng() % 1440));
    }
    for (int8_t& f : factory) f = static_cast<int8_t>(rng() % kFactoryActions);
  };
  int replayed_steps = 0;
  for (int round = 0; round < 3; ++round) {
    for (int t = 0; t < 20 + 30 * round; ++t) {  // into the game
      random_choices();
      ASSERT_OK(env->Step(robot, factory, step));
    }
    const int e = round % 2;
    ASSERT_OK_AND_ASSIGN(
        lux::Game start,
        lux::DecodeGame(lux::EncodeGame(env->game(e)), config.env));
    GameStepper replay(spec, options, std::move(start));
    std::vector<float> obs(spec.obs_floats());
    std::vector<uint32_t> robot_mask(cells);
    std::vector<uint8_t> factory_mask(cells);
    ActionMasks scratch;
    std::vector<RobotChoice> unpacked_robot(2 * cells);
    std::vector<int8_t> unpacked_factory(2 * cells);
    for (int t = 0; t < 40; ++t) {
      random_choices();
      // What goes on the wire for game e: both sides' choices, packed.
      ChoiceWriter writer;
      for (int p = 0; p < 2; ++p) {
        const size_t at = static_cast<size_t>(e * 2 + p) * cells;
        writer.Add(env->game(e), p, spec, &robot[at], &factory[at]);
      }
      const std::string wire = writer.Finish();
      ASSERT_OK(env->Step(robot, factory, step));
      ChoiceReader reader(wire);
      for (int p = 0; p < 2; ++p) {
        ASSERT_OK(reader.Read(replay.game(), p, spec, &unpacked_robot[p * cells],
                              &unpacked_factory[p * cells]));
      }
      ASSERT_OK(reader.Finish());
      const GameStepOutcome outcome = replay.Step(
          {&unpacked_robot[0], &unpacked_robot[cells]},
          {&unpacked_factory[0], &unpacked_factory[cells]}, step.phase);
      ++replayed_steps;
      for (int p = 0; p < 2; ++p) {
        ASSERT_EQ(outcome.rewards[p], step.rewards[e * 2 + p]) << "t " << t;
      }
      ASSERT_EQ(outcome.result.done, step.dones[e] != 0) << "t " << t;
      if (outcome.result.done) break;  // the env has started its next game
      ASSERT_EQ(lux::GameHash(replay.game()), lux::GameHash(env->game(e)));
      for (int p = 0; p < 2; ++p) {
        const size_t row = static_cast<size_t>(e * 2 + p);
        replay.WriteView(p, obs.data(), robot_mask.data(), factory_mask.data(),
                         scratch);
        ASSERT_EQ(0, std::memcmp(obs.data(),
                                 step.obs.data() + row * spec.obs_floats(),
                                 obs.size() * sizeof(float)))
            << "planes, t " << t;
        ASSERT_EQ(0, std::memcmp(robot_mask.data(),
                                 step.robot_mask.data() + row * cells,
                                 cells * sizeof(uint32_t)))
            << "robot mask, t " << t;
        ASSERT_EQ(0, std::memcmp(factory_mask.data(),
                                 step.factory_mask.data() + row * cells,
                                 static_cast<size_t>(cells)))
            << "factory mask, t " << t;
      }
    }
  }
  EXPECT_GE(replayed_steps, 60);
}

}  // namespace
}  // namespace luxrl::rl
