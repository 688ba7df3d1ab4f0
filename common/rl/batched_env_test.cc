#include "common/rl/batched_env.h"

#include <cstring>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "common/lux/mapgen.h"
#include "common/lux/testing/random_game.h"
#include "common/rl/features.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using lux::testing::UniformInt;

// A uniformly random allowed index of the bits [offset, offset + size) of
// `mask`; 0 if none.
int8_t PickAllowed(uint32_t mask, int offset, int size, std::mt19937_64& rng) {
  int allowed[8];
  int n = 0;
  for (int i = 0; i < size; ++i) {
    if (mask >> (offset + i) & 1u) allowed[n++] = i;
  }
  if (n == 0) return 0;
  return static_cast<int8_t>(allowed[UniformInt(rng, 0, n - 1)]);
}

// Random choices drawn from the masks of `step`.
void RandomChoices(const BatchedStep& step, std::mt19937_64& rng,
                   std::vector<RobotChoice>& robot,
                   std::vector<int8_t>& factory) {
  robot.assign(step.robot_mask.size(), RobotChoice{});
  factory.assign(step.factory_mask.size(), 0);
  for (size_t i = 0; i < step.robot_mask.size(); ++i) {
    const uint32_t m = step.robot_mask[i];
    if (m != 0) {
      RobotChoice& c = robot[i];
      c.type =
          PickAllowed(m, kRobotComponentOffset[0], kRobotComponentSize[0], rng);
      c.move_direction =
          PickAllowed(m, kRobotComponentOffset[1], kRobotComponentSize[1], rng);
      c.transfer_direction =
          PickAllowed(m, kRobotComponentOffset[2], kRobotComponentSize[2], rng);
      c.amount =
          PickAllowed(m, kRobotComponentOffset[3], kRobotComponentSize[3], rng);
      c.resource =
          PickAllowed(m, kRobotComponentOffset[4], kRobotComponentSize[4], rng);
    }
    if (step.factory_mask[i] != 0) {
      factory[i] = PickAllowed(step.factory_mask[i], 0, kFactoryActions, rng);
    }
  }
}

uint64_t Fnv(const void* data, size_t bytes,
             uint64_t h = 1469598103934665603ULL) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ULL;
  return h;
}

template <typename T>
uint64_t HashVector(const std::vector<T>& v, uint64_t h) {
  return Fnv(v.data(), v.size() * sizeof(T), h);
}

uint64_t HashStep(const BatchedStep& s) {
  uint64_t h = 1469598103934665603ULL;
  h = HashVector(s.obs, h);
  h = HashVector(s.robot_mask, h);
  h = HashVector(s.factory_mask, h);
  h = HashVector(s.rewards, h);
  h = HashVector(s.dones, h);
  for (const FinishedGame& f : s.finished) {
    const int64_t v[6] = {
        f.env,    f.map_seed, f.final_rewards[0], f.final_rewards[1],
        f.winner, f.length};
    h = Fnv(v, sizeof(v), h);
  }
  return h;
}

BatchedEnvConfig SmallConfig(int num_envs, int num_threads) {
  BatchedEnvConfig c;
  c.num_envs = num_envs;
  c.num_threads = num_threads;
  c.env.max_episode_length = 30;
  c.seed = 12345;
  return c;
}

// Runs `steps` random masked steps after Reset(seeds); returns the per-step
// hashes (reset first).
std::vector<uint64_t> RunSteps(const BatchedEnvConfig& config,
                               const std::vector<int64_t>& seeds, int steps,
                               uint64_t policy_seed,
                               int* finished_games = nullptr) {
  std::vector<uint64_t> hashes;
  absl::StatusOr<std::unique_ptr<BatchedEnv>> env = BatchedEnv::Create(config);
  EXPECT_OK(env);
  if (!env.ok()) return hashes;
  BatchedStep out;
  EXPECT_OK((*env)->Reset(seeds, out));
  hashes.push_back(HashStep(out));
  std::mt19937_64 rng(policy_seed);
  std::vector<RobotChoice> robot;
  std::vector<int8_t> factory;
  int finished = 0;
  for (int t = 0; t < steps; ++t) {
    RandomChoices(out, rng, robot, factory);
    EXPECT_OK((*env)->Step(robot, factory, out));
    finished += static_cast<int>(out.finished.size());
    hashes.push_back(HashStep(out));
  }
  if (finished_games) *finished_games = finished;
  return hashes;
}

// Row `row` of the batched outputs holds exactly what WritePlanes and
// ComputeMasks give for `player` in `game`.
void ExpectRowDescribes(const Spec& spec, const BatchedStep& out, int64_t row,
                        const lux::Game& game, int player) {
  std::vector<float> planes(spec.obs_floats());
  WritePlanes(spec, game, player, planes.data());
  EXPECT_EQ(0,
            std::memcmp(planes.data(), out.obs.data() + row * spec.obs_floats(),
                        planes.size() * sizeof(float)));
  ActionMasks masks;
  ComputeMasks(spec, game, player, masks);
  EXPECT_TRUE(std::equal(masks.robot.begin(), masks.robot.end(),
                         out.robot_mask.begin() + row * spec.num_cells()));
  EXPECT_TRUE(std::equal(masks.factory.begin(), masks.factory.end(),
                         out.factory_mask.begin() + row * spec.num_cells()));
}

TEST(BatchedEnvTest, CreateValidatesTheConfig) {
  BatchedEnvConfig c = SmallConfig(2, 1);
  c.num_envs = 0;
  EXPECT_THAT(BatchedEnv::Create(c),
              StatusIs(absl::StatusCode::kInvalidArgument));
  c = SmallConfig(2, 0);
  EXPECT_THAT(BatchedEnv::Create(c),
              StatusIs(absl::StatusCode::kInvalidArgument));
  c = SmallConfig(2, 1);
  c.features = {"rubble", "no_such_plane"};
  EXPECT_THAT(BatchedEnv::Create(c),
              StatusIs(absl::StatusCode::kInvalidArgument));
  c = SmallConfig(2, 8);  // more threads than envs is fine
  EXPECT_OK(BatchedEnv::Create(c));
}

TEST(BatchedEnvTest, ResetShapesAndContents) {
  const BatchedEnvConfig config = SmallConfig(3, 2);
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(config));
  BatchedStep out;
  ASSERT_OK(env->Reset({11, 22, 33}, out));
  const Spec& spec = env->spec();
  EXPECT_EQ(spec.num_planes(), 17);
  EXPECT_EQ(env->num_envs(), 3);
  EXPECT_EQ(out.obs.size(), 3u * 2 * spec.obs_floats());
  EXPECT_EQ(out.robot_mask.size(), 3u * 2 * spec.num_cells());
  EXPECT_EQ(out.factory_mask.size(), 3u * 2 * spec.num_cells());
  EXPECT_EQ(out.rewards, std::vector<float>(6, 0.0f));
  EXPECT_EQ(out.dones, std::vector<uint8_t>(3, 0));
  EXPECT_TRUE(out.finished.empty());
  EXPECT_FALSE(out.phase.sparse);
  EXPECT_EQ(env->env_steps(), 0);
  for (int e = 0; e < 3; ++e) {
    const lux::Game& g = env->game(e);
    EXPECT_EQ(g.phase(), lux::Phase::kMain);
    EXPECT_EQ(g.state().real_env_steps(), 0);
    // The seed's official map: same rubble as ResetGame.
    ASSERT_OK_AND_ASSIGN(lux::Game fresh,
                         lux::ResetGame(config.env, 11 * (e + 1)));
    ASSERT_OK_AND_ASSIGN(lux::Game placed,
                         PlayBidAndPlacement(fresh, config.placement));
    EXPECT_EQ(g.state().board.rubble, placed.state().board.rubble);
    EXPECT_EQ(g.state().board.ice, placed.state().board.ice);
    for (int p = 0; p < 2; ++p) {
      const int64_t row = e * 2 + p;
      ExpectRowDescribes(spec, out, row, g, p);
    }
  }
}

TEST(BatchedEnvTest, ResetValidatesSeeds) {
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(SmallConfig(2, 1)));
  BatchedStep out;
  EXPECT_THAT(env->Reset({1, 2, 3}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->Reset({1}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->Reset({1, -1}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->Reset({int64_t{1} << 32, 1}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_OK(env->Reset({0, (int64_t{1} << 32) - 1}, out));
}

TEST(BatchedEnvTest, StepBeforeResetFails) {
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(SmallConfig(2, 1)));
  BatchedStep out;
  const size_t n = 2 * 2 * env->spec().num_cells();
  EXPECT_THAT(
      env->Step(std::vector<RobotChoice>(n), std::vector<int8_t>(n), out),
      StatusIs(absl::StatusCode::kFailedPrecondition));
}

TEST(BatchedEnvTest, IdleTurnsDesynchroniseTheGames) {
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(SmallConfig(3, 2)));
  BatchedStep out;
  EXPECT_THAT(env->IdleTurns({0, 1, 2}, out),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  ASSERT_OK(env->Reset({}, out));
  EXPECT_THAT(env->IdleTurns({0, 1}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->IdleTurns({0, -1, 2}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  const int start = env->game(0).state().real_env_steps();
  // Games last 30 turns here: game 2 ends after 30 idle turns and its next
  // game idles the remaining 10.
  ASSERT_OK(env->IdleTurns({0, 5, 40}, out));
  EXPECT_EQ(env->game(0).state().real_env_steps(), start);
  EXPECT_EQ(env->game(1).state().real_env_steps(), start + 5);
  EXPECT_EQ(env->game(2).state().real_env_steps(), start + 10);
  EXPECT_EQ(env->env_steps(), 0);  // idle turns are not learner steps
  EXPECT_TRUE(out.finished.empty());
  for (float r : out.rewards) EXPECT_EQ(r, 0.0f);
  // The outputs describe the advanced games: the next step's dense reward
  // starts from their statistics (no reward for the idle turns).
  const std::vector<RobotChoice> robot(3 * 2 * env->spec().num_cells());
  const std::vector<int8_t> factory(robot.size(), 0);
  ASSERT_OK(env->Step(robot, factory, out));
  for (float r : out.rewards) EXPECT_EQ(r, 0.0f);
}

TEST(BatchedEnvTest, StepRejectsBadInput) {
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(SmallConfig(2, 2)));
  BatchedStep out;
  ASSERT_OK(env->Reset({5, 6}, out));
  const size_t n = 2 * 2 * env->spec().num_cells();
  std::vector<RobotChoice> robot(n);
  std::vector<int8_t> factory(n, 0);
  EXPECT_THAT(env->Step(std::vector<RobotChoice>(n - 1), factory, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->Step(robot, std::vector<int8_t>(n + 1), out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(env->Step({}, {}, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  const lux::State before = env->game(1).state();
  const size_t cell = n - 7;  // env 1, player 1
  for (int component = 0; component < 5; ++component) {
    for (int8_t bad : {static_cast<int8_t>(kRobotComponentSize[component]),
                       int8_t{-1}, int8_t{127}, int8_t{-128}}) {
      std::vector<RobotChoice> r = robot;
      int8_t* fields[5] = {&r[cell].type, &r[cell].move_direction,
                           &r[cell].transfer_direction, &r[cell].amount,
                           &r[cell].resource};
      *fields[component] = bad;
      EXPECT_THAT(env->Step(r, factory, out),
                  StatusIs(absl::StatusCode::kInvalidArgument,
                           testing::HasSubstr("env 1")))
          << component << " " << int{bad};
    }
  }
  for (int8_t bad : {int8_t{4}, int8_t{-1}, int8_t{100}}) {
    std::vector<int8_t> f = factory;
    f[3] = bad;
    EXPECT_THAT(env->Step(robot, f, out),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         testing::HasSubstr("factory")));
  }
  // Nothing was stepped.
  EXPECT_EQ(env->env_steps(), 0);
  EXPECT_EQ(env->game(1).state().env_steps, before.env_steps);
  EXPECT_EQ(lux::testing::StateHash(env->game(1).state()),
            lux::testing::StateHash(before));
  // The largest in-range values are accepted.
  RobotChoice max{kRobotActionTypes - 1, kMoveDirections - 1,
                  kTransferDirections - 1, kTransferAmounts - 1,
                  kTransferResources - 1};
  EXPECT_OK(env->Step(std::vector<RobotChoice>(n, max),
                      std::vector<int8_t>(n, 3), out));
  EXPECT_EQ(env->env_steps(), 2);
}

TEST(BatchedEnvTest, OutputsAreWhatTheFeatureAndMaskFunctionsWrite) {
  const BatchedEnvConfig config = SmallConfig(2, 2);
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(config));
  const Spec& spec = env->spec();
  BatchedStep out;
  ASSERT_OK(env->Reset({101, 202}, out));
  std::mt19937_64 rng(3);
  std::vector<RobotChoice> robot;
  std::vector<int8_t> factory;
  for (int t = 0; t < 12; ++t) {
    std::array<lux::Stats, 4> before;
    for (int e = 0; e < 2; ++e) {
      for (int p = 0; p < 2; ++p)
        before[e * 2 + p] = env->game(e).state().stats[p];
    }
    RandomChoices(out, rng, robot, factory);
    // Stepping a copy of game 0 by hand with the decoded actions gives the
    // env's game.
    lux::Game manual = env->game(0);
    lux::JointAction joint;
    for (int p = 0; p < 2; ++p) {
      joint[p] =
          DecodeActions(spec, manual, p, robot.data() + p * spec.num_cells(),
                        factory.data() + p * spec.num_cells(), config.decode);
    }
    manual.Step(joint);
    ASSERT_OK(env->Step(robot, factory, out));
    EXPECT_EQ(lux::testing::StateHash(manual.state()),
              lux::testing::StateHash(env->game(0).state()));
    for (int e = 0; e < 2; ++e) {
      for (int p = 0; p < 2; ++p) {
        const int row = e * 2 + p;
        const lux::Game& g = env->game(e);
        EXPECT_FLOAT_EQ(out.rewards[row], static_cast<float>(DenseReward(
                                              before[row], g.state().stats[p],
                                              config.curriculum.dense)));
        ExpectRowDescribes(spec, out, row, g, p);
      }
    }
  }
  EXPECT_EQ(env->env_steps(), 24);
}

TEST(BatchedEnvTest, SameSeedSameOutputs) {
  const BatchedEnvConfig config = SmallConfig(3, 1);
  const auto a = RunSteps(config, {7, 8, 9}, 40, 99);
  const auto b = RunSteps(config, {7, 8, 9}, 40, 99);
  EXPECT_EQ(a, b);
  // Derived seeds too.
  EXPECT_EQ(RunSteps(config, {}, 5, 1), RunSteps(config, {}, 5, 1));
  // Another config seed draws other maps.
  BatchedEnvConfig other = config;
  other.seed = 54321;
  EXPECT_NE(RunSteps(config, {}, 0, 1), RunSteps(other, {}, 0, 1));
}

TEST(BatchedEnvTest, ThreadCountDoesNotChangeResults) {
  int finished = 0;
  const auto one = RunSteps(SmallConfig(5, 1), {}, 50, 2024, &finished);
  EXPECT_GE(finished, 5);  // every game reaches the 30-turn limit at least once
  for (int threads : {2, 3, 5}) {
    EXPECT_EQ(RunSteps(SmallConfig(5, threads), {}, 50, 2024), one)
        << threads << " threads";
  }
}

TEST(BatchedEnvTest, AutoResetRecordsFinishedGames) {
  BatchedEnvConfig config = SmallConfig(4, 2);
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(config));
  BatchedStep out;
  const std::vector<int64_t> seeds = {41, 42, 43, 44};
  ASSERT_OK(env->Reset(seeds, out));
  std::mt19937_64 rng(5);
  std::vector<RobotChoice> robot;
  std::vector<int8_t> factory;
  std::vector<FinishedGame> all;
  std::vector<int> games_per_env(4, 0);
  for (int t = 1; t <= 65; ++t) {
    std::array<lux::Game, 4> before = {env->game(0), env->game(1), env->game(2),
                                       env->game(3)};
    RandomChoices(out, rng, robot, factory);
    ASSERT_OK(env->Step(robot, factory, out));
    std::set<int> finished_envs;
    for (const FinishedGame& f : out.finished) {
      EXPECT_TRUE(finished_envs.insert(f.env).second);
      all.push_back(f);
    }
    for (int e = 0; e < 4; ++e) {
      EXPECT_EQ(out.dones[e] != 0, finished_envs.count(e) == 1);
      if (out.dones[e]) {
        // The new game starts at main turn 0.
        EXPECT_EQ(env->game(e).state().real_env_steps(), 0);
        EXPECT_EQ(env->game(e).phase(), lux::Phase::kMain);
        games_per_env[e]++;
      } else {
        EXPECT_EQ(env->game(e).state().real_env_steps(),
                  before[e].state().real_env_steps() + 1);
      }
    }
    for (size_t i = 1; i < out.finished.size(); ++i) {
      EXPECT_LT(out.finished[i - 1].env, out.finished[i].env);
    }
  }
  ASSERT_GE(all.size(), 8u);
  std::set<int64_t> map_seeds;
  for (const FinishedGame& f : all) {
    EXPECT_GE(f.length, 1);
    EXPECT_LE(f.length, 30);
    const int expected_winner = f.final_rewards[0] > f.final_rewards[1]   ? 0
                                : f.final_rewards[1] > f.final_rewards[0] ? 1
                                                                          : -1;
    EXPECT_EQ(f.winner, expected_winner);
    EXPECT_GE(f.map_seed, 0);
    EXPECT_LE(f.map_seed, (int64_t{1} << 32) - 1);
    map_seeds.insert(f.map_seed);
  }
  // The first game of each env ran on its Reset seed.
  for (int e = 0; e < 4; ++e) {
    auto it = std::find_if(all.begin(), all.end(),
                           [&](const FinishedGame& f) { return f.env == e; });
    ASSERT_NE(it, all.end());
    EXPECT_EQ(it->map_seed, seeds[e]);
  }
  // Later games ran on other (derived) maps.
  EXPECT_GT(map_seeds.size(), 4u);
}

TEST(BatchedEnvTest, SparseRewardsAfterTheCurriculumSwitch) {
  BatchedEnvConfig config = SmallConfig(3, 2);
  config.curriculum.dense_until_env_steps = 3 * 10;  // 10 batched steps
  config.curriculum.lichen_scale = 0.001;
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(config));
  BatchedStep out;
  ASSERT_OK(env->Reset({}, out));
  std::mt19937_64 rng(8);
  std::vector<RobotChoice> robot;
  std::vector<int8_t> factory;
  int sparse_finishes = 0;
  for (int t = 0; t < 35; ++t) {
    RandomChoices(out, rng, robot, factory);
    ASSERT_OK(env->Step(robot, factory, out));
    EXPECT_EQ(out.phase.sparse, t >= 10) << t;
    if (!out.phase.sparse) {
      EXPECT_EQ(out.phase.gamma, config.curriculum.dense_gamma);
      continue;
    }
    EXPECT_EQ(out.phase.gamma, 1.0);
    EXPECT_EQ(out.phase.lambda, 1.0);
    for (int e = 0; e < 3; ++e) {
      if (!out.dones[e]) {
        EXPECT_EQ(out.rewards[e * 2], 0.0f);
        EXPECT_EQ(out.rewards[e * 2 + 1], 0.0f);
      }
    }
    for (const FinishedGame& f : out.finished) {
      ++sparse_finishes;
      for (int p = 0; p < 2; ++p) {
        EXPECT_EQ(out.rewards[f.env * 2 + p],
                  static_cast<float>(SparseReward(f.final_rewards, p, 0.001)));
      }
    }
  }
  EXPECT_GE(sparse_finishes, 3);
}

TEST(BatchedEnvTest, ResetFromBoard) {
  BatchedEnvConfig config = SmallConfig(3, 3);
  ASSERT_OK_AND_ASSIGN(auto env, BatchedEnv::Create(config));
  ASSERT_OK_AND_ASSIGN(lux::GeneratedMap map, lux::GenerateMap(config.env, 77));
  BatchedStep out;
  lux::Board small = lux::Board::Empty(32, 2);
  EXPECT_THAT(env->ResetFromBoard(small, out),
              StatusIs(absl::StatusCode::kInvalidArgument));
  ASSERT_OK(env->ResetFromBoard(map.board, out));
  const uint64_t h0 = lux::testing::StateHash(env->game(0).state());
  for (int e = 1; e < 3; ++e)
    EXPECT_EQ(lux::testing::StateHash(env->game(e).state()), h0);
  const size_t per_player = env->spec().obs_floats();
  for (int row = 1; row < 6; ++row) {
    EXPECT_EQ(0, std::memcmp(out.obs.data() + (row % 2) * per_player,
                             out.obs.data() + row * per_player,
                             per_player * sizeof(float)));
  }
  // Same board as ResetGame(77) gives.
  ASSERT_OK_AND_ASSIGN(lux::Game fresh, lux::ResetGame(config.env, 77));
  ASSERT_OK_AND_ASSIGN(lux::Game placed,
                       PlayBidAndPlacement(fresh, config.placement));
  EXPECT_EQ(lux::testing::StateHash(placed.state()), h0);
  // Finished games restart on the same board.
  std::mt19937_64 rng(4);
  std::vector<RobotChoice> robot;
  std::vector<int8_t> factory;
  int finished = 0;
  for (int t = 0; t < 31; ++t) {
    RandomChoices(out, rng, robot, factory);
    ASSERT_OK(env->Step(robot, factory, out));
    for (const FinishedGame& f : out.finished) {
      ++finished;
      EXPECT_EQ(f.map_seed, -1);
      EXPECT_EQ(lux::testing::StateHash(env->game(f.env).state()), h0);
    }
  }
  EXPECT_GE(finished, 3);
}

TEST(BatchedEnvTest, ManyPoolsStartAndStopCleanly) {
  for (int i = 0; i < 20; ++i) {
    ASSERT_OK_AND_ASSIGN(auto env,
                         BatchedEnv::Create(SmallConfig(4, 1 + i % 4)));
    if (i % 2 == 0) {
      BatchedStep out;
      ASSERT_OK(env->Reset({}, out));
    }
  }
}

}  // namespace
}  // namespace luxrl::rl
