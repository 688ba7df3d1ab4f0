#include "common/rl/batched_env.h"

#include <algorithm>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/lux/mapgen.h"
#include "common/rl/features.h"
#include "common/rl/game_step.h"
#include "common/util/check.h"
#include "common/util/seed.h"

namespace luxrl::rl {
namespace {

constexpr int64_t kMaxMapSeed = 0xffffffffLL;  // map seeds are in [0, 2^32 - 1]
// How many consecutive seeds to try when a seed's map cannot be made (board
// seed 0).
constexpr int kSeedAttempts = 16;

// Game `env`'s `index`-th map seed (mod 2^32).
int64_t DeriveMapSeed(uint64_t seed, int env, int64_t index) {
  using util::SplitMix64;
  uint64_t h = SplitMix64(seed);
  h = SplitMix64(h ^ static_cast<uint64_t>(env));
  h = SplitMix64(h ^ static_cast<uint64_t>(index));
  return static_cast<int64_t>(h & 0xffffffffULL);
}

// A fixed set of threads that run one job at a time: `Run(fn)` calls fn(block)
// for every block in [0, size()), block 0 on the calling thread, and returns
// when all are done.
class WorkerPool {
 public:
  explicit WorkerPool(int size) : size_(size) {
    for (int block = 1; block < size_; ++block) {
      threads_.emplace_back([this, block] { Loop(block); });
    }
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    start_cv_.notify_all();
    for (std::thread& t : threads_) t.join();
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int size() const { return size_; }

  void Run(const std::function<void(int)>& fn) {
    if (size_ == 1) {
      fn(0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      job_ = &fn;
      ++generation_;
      pending_ = size_ - 1;
    }
    start_cv_.notify_all();
    fn(0);
    std::unique_lock<std::mutex> lock(mu_);
    done_cv_.wait(lock, [this] { return pending_ == 0; });
    job_ = nullptr;
  }

 private:
  void Loop(int block) {
    uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      start_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      const std::function<void(int)>* job = job_;
      lock.unlock();
      (*job)(block);
      lock.lock();
      if (--pending_ == 0) done_cv_.notify_one();
    }
  }

  const int size_;
  std::mutex mu_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  const std::function<void(int)>* job_ = nullptr;
  uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

struct EnvSlot {
  std::optional<GameStepper> stepper;
  int64_t map_seed = -1;      // -1 for a recorded board
  int64_t games_started = 0;  // index of the next derived map seed
  bool from_board = false;
  ActionMasks masks;  // scratch
  std::optional<FinishedGame> finished;
  absl::Status status;
};

absl::Status CheckChoice(const RobotChoice& c) {
  if (static_cast<uint8_t>(c.type) >= kRobotActionTypes) {
    return absl::InvalidArgumentError(
        absl::StrCat("robot type ", c.type, " not in [0, 6)"));
  }
  if (static_cast<uint8_t>(c.move_direction) >= kMoveDirections) {
    return absl::InvalidArgumentError(
        absl::StrCat("move direction ", c.move_direction, " not in [0, 4)"));
  }
  if (static_cast<uint8_t>(c.transfer_direction) >= kTransferDirections) {
    return absl::InvalidArgumentError(absl::StrCat(
        "transfer direction ", c.transfer_direction, " not in [0, 5)"));
  }
  if (static_cast<uint8_t>(c.amount) >= kTransferAmounts) {
    return absl::InvalidArgumentError(
        absl::StrCat("amount ", c.amount, " not in [0, 4)"));
  }
  if (static_cast<uint8_t>(c.resource) >= kTransferResources) {
    return absl::InvalidArgumentError(
        absl::StrCat("resource ", c.resource, " not in [0, 3)"));
  }
  return absl::OkStatus();
}

// Whether all `count` robot and factory choices are in range. RobotChoice is
// five int8 fields, so the robot choices are checked as bytes against a
// repeating pattern of the five limits (80 bytes = 16 choices per block, which
// the compiler vectorises).
bool AllInRange(const RobotChoice* robot, const int8_t* factory,
                int64_t count) {
  static_assert(sizeof(RobotChoice) == 5,
                "RobotChoice must be five packed int8 fields");
  static constexpr uint8_t kLimits[5] = {kRobotActionTypes, kMoveDirections,
                                         kTransferDirections, kTransferAmounts,
                                         kTransferResources};
  constexpr int kBlock = 80;
  struct Pattern {
    uint8_t v[kBlock];
  };
  static constexpr Pattern kPattern = [] {
    Pattern p{};
    for (int i = 0; i < kBlock; ++i) p.v[i] = kLimits[i % 5];
    return p;
  }();
  const auto* bytes = reinterpret_cast<const uint8_t*>(robot);
  const int64_t n = count * 5;
  uint8_t bad = 0;
  int64_t i = 0;
  for (; i + kBlock <= n; i += kBlock) {
    for (int j = 0; j < kBlock; ++j)
      bad |= static_cast<uint8_t>(bytes[i + j] >= kPattern.v[j]);
  }
  for (; i < n; ++i) bad |= static_cast<uint8_t>(bytes[i] >= kLimits[i % 5]);
  const auto* f = reinterpret_cast<const uint8_t*>(factory);
  for (int64_t k = 0; k < count; ++k)
    bad |= static_cast<uint8_t>(f[k] >= kFactoryActions);
  return bad == 0;
}

}  // namespace

struct BatchedEnv::Impl {
  Impl(const BatchedEnvConfig& c, Spec s)
      : config(c),
        spec(std::move(s)),
        step_options{c.decode, c.masks, c.curriculum} {}

  BatchedEnvConfig config;
  Spec spec;
  GameStepOptions step_options;
  std::vector<EnvSlot> envs;
  std::unique_ptr<WorkerPool> pool;
  std::shared_ptr<const lux::Game>
      board_start;  // main turn 0 of the recorded board
  int64_t env_steps = 0;
  bool has_games = false;

  int E() const { return static_cast<int>(envs.size()); }
  int64_t HW() const { return spec.num_cells(); }

  // Calls fn(e) for every env, the envs split into contiguous blocks, one per
  // thread.
  void ForEachEnv(const std::function<void(int)>& fn) {
    const int blocks = pool->size();
    const int n = E();
    pool->Run([&](int block) {
      const int begin =
          static_cast<int>(static_cast<int64_t>(n) * block / blocks);
      const int end =
          static_cast<int>(static_cast<int64_t>(n) * (block + 1) / blocks);
      for (int e = begin; e < end; ++e) fn(e);
    });
  }

  void PrepareOutputs(BatchedStep& out) const {
    const size_t n = static_cast<size_t>(E()) * 2;
    out.obs.resize(n * spec.obs_floats());
    out.robot_mask.resize(n * HW());
    out.factory_mask.resize(n * HW());
    out.rewards.assign(n, 0.0f);
    out.dones.assign(E(), 0);
    out.finished.clear();
  }

  void StartGame(EnvSlot& slot, lux::Game game, int64_t map_seed,
                 bool from_board) {
    slot.stepper.emplace(spec, step_options, std::move(game));
    slot.map_seed = map_seed;
    slot.from_board = from_board;
    slot.games_started += 1;
  }

  // A new game on `seed`'s map (or the next seeds' when a map cannot be made).
  absl::Status StartSeedGame(EnvSlot& slot, int64_t seed) {
    absl::Status last;
    for (int k = 0; k < kSeedAttempts; ++k) {
      const int64_t s = (seed + k) & kMaxMapSeed;
      absl::StatusOr<lux::Game> reset = lux::ResetGame(config.env, s);
      if (!reset.ok()) {
        last = reset.status();
        continue;
      }
      absl::StatusOr<lux::Game> game =
          PlayBidAndPlacement(*std::move(reset), config.placement);
      if (!game.ok()) {
        last = game.status();
        continue;
      }
      StartGame(slot, *std::move(game), s, /*from_board=*/false);
      return absl::OkStatus();
    }
    return absl::InternalError(absl::StrCat("no playable map for seeds ", seed,
                                            "..", seed + kSeedAttempts - 1,
                                            ": ", last.message()));
  }

  // The next game of env `e` after one finished: the recorded board again, or a
  // derived seed.
  absl::Status StartNextGame(int e) {
    EnvSlot& slot = envs[e];
    if (slot.from_board) {
      StartGame(slot, *board_start, -1, /*from_board=*/true);
      return absl::OkStatus();
    }
    return StartSeedGame(slot,
                         DeriveMapSeed(config.seed, e, slot.games_started));
  }

  void WriteEnvOutputs(int e, BatchedStep& out) {
    EnvSlot& slot = envs[e];
    for (int p = 0; p < 2; ++p) {
      const int64_t row = static_cast<int64_t>(e) * 2 + p;
      slot.stepper->WriteView(p, out.obs.data() + row * spec.obs_floats(),
                              out.robot_mask.data() + row * HW(),
                              out.factory_mask.data() + row * HW(), slot.masks);
    }
  }

  void StepEnv(int e, const std::vector<RobotChoice>& robot,
               const std::vector<int8_t>& factory, const CurriculumPhase& phase,
               BatchedStep& out) {
    EnvSlot& slot = envs[e];
    slot.finished.reset();
    slot.status = absl::OkStatus();
    const size_t row0 = static_cast<size_t>(e) * 2 * HW();
    const size_t row1 = row0 + HW();
    const GameStepOutcome outcome = slot.stepper->Step(
        {robot.data() + row0, robot.data() + row1},
        {factory.data() + row0, factory.data() + row1}, phase);
    for (int p = 0; p < 2; ++p) {
      out.rewards[static_cast<size_t>(e) * 2 + p] = outcome.rewards[p];
    }
    const lux::StepResult& result = outcome.result;
    out.dones[e] = result.done ? 1 : 0;
    if (result.done) {
      const lux::Game& game = slot.stepper->game();
      FinishedGame f;
      f.env = e;
      f.map_seed = slot.map_seed;
      f.final_rewards = result.rewards;
      f.winner = result.rewards[0] > result.rewards[1]   ? 0
                 : result.rewards[1] > result.rewards[0] ? 1
                                                         : -1;
      f.length = std::max(0, game.state().real_env_steps());
      f.stats = {game.state().stats[0], game.state().stats[1]};
      // Moved, not copied: the slot starts its next game right away.
      f.last_state.emplace(slot.stepper->TakeGame());
      slot.finished = std::move(f);
      slot.status = StartNextGame(e);
      if (!slot.status.ok()) return;
    }
    WriteEnvOutputs(e, out);
  }
};

absl::StatusOr<std::unique_ptr<BatchedEnv>> BatchedEnv::Create(
    const BatchedEnvConfig& config) {
  if (config.num_envs < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_envs ", config.num_envs, " < 1"));
  }
  if (config.num_threads < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_threads ", config.num_threads, " < 1"));
  }
  absl::StatusOr<Spec> spec =
      Spec::Create(config.env.map_size, config.features, config.actions);
  if (!spec.ok()) return spec.status();
  auto impl = std::make_unique<Impl>(config, *std::move(spec));
  impl->envs.resize(config.num_envs);
  impl->pool = std::make_unique<WorkerPool>(
      std::min(config.num_threads, config.num_envs));
  return std::unique_ptr<BatchedEnv>(new BatchedEnv(std::move(impl)));
}

BatchedEnv::BatchedEnv(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
BatchedEnv::~BatchedEnv() = default;

const Spec& BatchedEnv::spec() const { return impl_->spec; }
int BatchedEnv::num_envs() const { return impl_->E(); }
int64_t BatchedEnv::env_steps() const { return impl_->env_steps; }

CurriculumPhase BatchedEnv::NextPhase() const {
  return PhaseAt(impl_->config.curriculum, impl_->env_steps);
}

void BatchedEnv::set_env_steps(int64_t env_steps) {
  LUXRL_CHECK(env_steps >= 0);
  impl_->env_steps = env_steps;
}

const lux::Game& BatchedEnv::game(int env) const {
  LUXRL_CHECK(env >= 0 && env < impl_->E());
  LUXRL_CHECK(impl_->envs[env].stepper.has_value());
  return impl_->envs[env].stepper->game();
}

int64_t BatchedEnv::map_seed(int env) const {
  LUXRL_CHECK(env >= 0 && env < impl_->E());
  return impl_->envs[env].map_seed;
}

absl::Status BatchedEnv::Reset(const std::vector<int64_t>& seeds,
                               BatchedStep& out) {
  Impl& m = *impl_;
  if (!seeds.empty() && static_cast<int>(seeds.size()) != m.E()) {
    return absl::InvalidArgumentError(
        absl::StrCat("got ", seeds.size(), " seeds for ", m.E(), " envs"));
  }
  for (size_t e = 0; e < seeds.size(); ++e) {
    if (seeds[e] < 0 || seeds[e] > kMaxMapSeed) {
      return absl::InvalidArgumentError(absl::StrCat(
          "seed ", seeds[e], " of env ", e, " is not in [0, 2^32 - 1]"));
    }
  }
  m.PrepareOutputs(out);
  m.ForEachEnv([&](int e) {
    EnvSlot& slot = m.envs[e];
    const int64_t seed =
        seeds.empty() ? DeriveMapSeed(m.config.seed, e, slot.games_started)
                      : seeds[e];
    slot.finished.reset();
    slot.status = m.StartSeedGame(slot, seed);
    if (slot.status.ok()) m.WriteEnvOutputs(e, out);
  });
  for (const EnvSlot& slot : m.envs) {
    if (!slot.status.ok()) {
      m.has_games = false;
      return slot.status;
    }
  }
  m.has_games = true;
  out.phase = PhaseAt(m.config.curriculum, m.env_steps);
  return absl::OkStatus();
}

absl::Status BatchedEnv::ResetFromBoard(const lux::Board& board,
                                        BatchedStep& out) {
  Impl& m = *impl_;
  if (board.size != m.spec.map_size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "board size ", board.size, " != map size ", m.spec.map_size()));
  }
  absl::StatusOr<lux::Game> fresh = lux::Game::FromBoard(m.config.env, board);
  if (!fresh.ok()) return fresh.status();
  absl::StatusOr<lux::Game> start =
      PlayBidAndPlacement(*std::move(fresh), m.config.placement);
  if (!start.ok()) return start.status();
  m.board_start = std::make_shared<const lux::Game>(*std::move(start));
  m.PrepareOutputs(out);
  m.ForEachEnv([&](int e) {
    EnvSlot& slot = m.envs[e];
    slot.finished.reset();
    slot.status = absl::OkStatus();
    m.StartGame(slot, *m.board_start, -1, /*from_board=*/true);
    m.WriteEnvOutputs(e, out);
  });
  m.has_games = true;
  out.phase = PhaseAt(m.config.curriculum, m.env_steps);
  return absl::OkStatus();
}

absl::Status BatchedEnv::IdleTurns(const std::vector<int>& idle,
                                   BatchedStep& out) {
  Impl& m = *impl_;
  if (!m.has_games) {
    return absl::FailedPreconditionError("IdleTurns before a successful Reset");
  }
  if (static_cast<int>(idle.size()) != m.E()) {
    return absl::InvalidArgumentError(
        absl::StrCat("idle turns: got ", idle.size(),
                     " counts, want one per env (", m.E(), ")"));
  }
  for (int e = 0; e < m.E(); ++e) {
    if (idle[e] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("idle turns of env ", e, " negative: ", idle[e]));
    }
  }
  m.PrepareOutputs(out);
  m.ForEachEnv([&](int e) {
    EnvSlot& slot = m.envs[e];
    slot.finished.reset();
    slot.status = absl::OkStatus();
    for (int t = 0; t < idle[e]; ++t) {
      // Both players send an empty action object: nothing is queued.
      if (!slot.stepper->Idle()) continue;
      slot.status = m.StartNextGame(e);
      if (!slot.status.ok()) return;
    }
    m.WriteEnvOutputs(e, out);
  });
  for (const EnvSlot& slot : m.envs) {
    if (!slot.status.ok()) {
      m.has_games = false;
      return slot.status;
    }
  }
  out.phase = PhaseAt(m.config.curriculum, m.env_steps);
  return absl::OkStatus();
}

absl::Status BatchedEnv::Step(const std::vector<RobotChoice>& robot,
                              const std::vector<int8_t>& factory,
                              BatchedStep& out) {
  Impl& m = *impl_;
  if (!m.has_games)
    return absl::FailedPreconditionError("Step before a successful Reset");
  const size_t expected = static_cast<size_t>(m.E()) * 2 * m.HW();
  if (robot.size() != expected) {
    return absl::InvalidArgumentError(absl::StrCat(
        "robot choices: got ", robot.size(), ", want E*2*H*W = ", expected));
  }
  if (factory.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("factory choices: got ", factory.size(),
                     ", want E*2*H*W = ", expected));
  }
  // Validate everything before stepping anything, so that a bad call changes
  // nothing. On the calling thread: the check is vectorised (about 1 us per
  // env) and cheaper than a wake-up.
  const int64_t per_env = 2 * m.HW();
  for (int e = 0; e < m.E(); ++e) {
    const int64_t begin = e * per_env;
    if (AllInRange(robot.data() + begin, factory.data() + begin, per_env))
      continue;
    for (int64_t i = begin; i < begin + per_env; ++i) {
      absl::Status s = CheckChoice(robot[i]);
      if (s.ok() && static_cast<uint8_t>(factory[i]) >= kFactoryActions) {
        s = absl::InvalidArgumentError(absl::StrCat("factory action ",
                                                    factory[i], " not in [0, ",
                                                    kFactoryActions, ")"));
      }
      if (s.ok()) continue;
      return absl::InvalidArgumentError(
          absl::StrCat("env ", e, " player ", (i / m.HW()) % 2, " cell ",
                       i % m.HW(), ": ", s.message()));
    }
  }

  const CurriculumPhase phase = PhaseAt(m.config.curriculum, m.env_steps);
  m.PrepareOutputs(out);
  m.ForEachEnv([&](int e) { m.StepEnv(e, robot, factory, phase, out); });
  m.env_steps += m.E();
  out.phase = phase;
  for (EnvSlot& slot : m.envs) {
    if (slot.finished.has_value()) {
      out.finished.push_back(*std::move(slot.finished));
      slot.finished.reset();
    }
  }
  for (const EnvSlot& slot : m.envs) {
    if (!slot.status.ok()) {
      m.has_games = false;  // that env has no game to step
      return slot.status;
    }
  }
  return absl::OkStatus();
}

}  // namespace luxrl::rl
