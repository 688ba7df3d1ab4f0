// make_fuzz_seeds OUT_DIR [CONFIG.textproto]...: writes seed inputs for
// every fuzz target into OUT_DIR/<target>/ from real data: segments of a
// short rollout (the uniform policy on both sides, as actors record them),
// game snapshots and observations of scripted and random games, kit JSON
// actions (valid, varied and malformed), encoded planes, league requests of
// every kind, and the given run configs with some --set lines.
// deploy/fuzz.sh runs it before fuzzing; a few of its files are committed
// under fuzz/corpus/ as the regression inputs the tests replay.
#include <ATen/CPUGeneratorImpl.h>
#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/lux/action_json.h"
#include "common/lux/game_codec.h"
#include "common/lux/obs_json.h"
#include "common/lux/testing/random_game.h"
#include "common/rl/batched_env.h"
#include "common/rl/features.h"
#include "common/rollout/opponents.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/rollout/segment_sink.h"
#include "fuzz/fuzz_games.h"
#include "fuzz/run_setup.h"
#include "league/protocol.h"
#include "proto/league.pb.h"

namespace luxrl::fuzz {
namespace {

class Writer {
 public:
  explicit Writer(std::string dir) : dir_(std::move(dir)) {}
  void Put(const std::string& target, const std::string& name,
           const std::string& bytes) {
    const std::string folder = dir_ + "/" + target;
    std::filesystem::create_directories(folder);
    std::ofstream(folder + "/" + name, std::ios::binary) << bytes;
    ++written_;
  }
  int written() const { return written_; }

 private:
  std::string dir_;
  int written_ = 0;
};

int Segments(Writer& out) {
  proto::RunConfig c = *config::LoadRunConfig("", {"env.num_envs=2"});
  rl::BatchedEnvConfig env_config = *config::BatchedEnvConfigOf(c);
  env_config.seed = 7;
  std::unique_ptr<rl::BatchedEnv> env = *rl::BatchedEnv::Create(env_config);
  rollout::UniformPolicy learner, opponent;
  rollout::FixedOpponent opponents(&opponent);
  rollout::RolloutWorker worker(std::move(env), &learner, &opponents);
  int n = 0;
  rollout::SegmentSink::Options options;
  options.segment_steps = 8;
  options.run_id = 1;
  options.model_fingerprint = config::ModelFingerprint(c);
  rollout::SegmentSink sink(worker.env().spec(), 2, options,
                            [&](proto::Segment&& s) {
                              if (n < 6) {
                                out.Put("segment_fuzzer",
                                        absl::StrCat("segment-", n, ".bin"),
                                        s.SerializeAsString());
                              }
                              ++n;
                            });
  if (!worker.Reset().ok()) return 1;
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(3);
  for (int step = 0; step < 40; ++step) {
    if (!worker.Collect(1, generator, &sink).ok()) return 1;
  }
  sink.Flush(worker.env());
  return n > 0 ? 0 : 1;
}

// The raw encoding inside a snapshot (game_codec_fuzzer wraps inputs like
// it): the varint size header skipped, the zlib body inflated.
std::string Raw(const std::string& snapshot) {
  size_t header = 0;
  uint64_t size = 0;
  for (int shift = 0; header < snapshot.size(); shift += 7) {
    const uint8_t b = static_cast<uint8_t>(snapshot[header++]);
    size |= static_cast<uint64_t>(b & 0x7f) << shift;
    if ((b & 0x80) == 0) break;
  }
  size >>= 1;  // zigzag of a positive number
  std::string raw(size, '\0');
  uLongf length = static_cast<uLongf>(size);
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &length,
                 reinterpret_cast<const Bytef*>(snapshot.data() + header),
                 static_cast<uLong>(snapshot.size() - header)) != Z_OK) {
    return std::string();
  }
  return raw;
}

void GamesAndJson(Writer& out) {
  const FuzzGames& g = Games();
  int k = 0;
  for (const lux::Game* game : {&g.bid, &g.placement, &g.main}) {
    const std::string snapshot = lux::EncodeGame(*game);
    out.Put("game_codec_fuzzer", absl::StrCat("game-", k, ".bin"), snapshot);
    out.Put("game_codec_fuzzer", absl::StrCat("raw-", k, ".bin"), Raw(snapshot));
    out.Put("obs_json_fuzzer", absl::StrCat("full-", k, ".json"),
            lux::FullObservation(game->state()).dump());
    ++k;
  }
  // A random game's later states, its deltas and its actions.
  std::mt19937_64 rng(11);
  lux::Game game = g.main;
  nlohmann::ordered_json previous = lux::FullObservation(game.state());
  for (int turn = 0; turn < 12 && !game.done(); ++turn) {
    nlohmann::ordered_json a0 = lux::testing::RandomPlayerActionJson(game, 0, rng);
    nlohmann::ordered_json a1 = lux::testing::RandomPlayerActionJson(game, 1, rng);
    const nlohmann::ordered_json joint = lux::testing::JointJson(a0, a1);
    if (turn % 3 == 0) {
      out.Put("action_json_fuzzer", absl::StrCat("main-", turn, ".json"),
              joint.dump());
    }
    game.Step(*lux::JointActionFromJson(joint, game.phase(), game.config()));
    if (turn % 4 == 0) {
      out.Put("obs_json_fuzzer", absl::StrCat("delta-", turn, ".json"),
              lux::ChangeObservation(game.state(), previous).dump());
      out.Put("game_codec_fuzzer", absl::StrCat("random-", turn, ".bin"),
              lux::EncodeGame(game));
    }
    previous = lux::FullObservation(game.state());
  }
  for (int p = 0; p < 2; ++p) {
    const lux::Game* phase_game = p == 0 ? &g.bid : &g.placement;
    out.Put("action_json_fuzzer", absl::StrCat("setup-", p, ".json"),
            lux::testing::JointJson(
                lux::testing::RandomPlayerActionJson(*phase_game, 0, rng),
                lux::testing::RandomPlayerActionJson(*phase_game, 1, rng))
                .dump());
    const rl::EncodedPlanes planes =
        rl::EncodePlanes(DefaultRun().spec, g.main, p);
    std::string bytes(8 + 2 * planes.values.size(), '\0');
    std::memcpy(bytes.data(), &planes.num_planes, 4);
    std::memcpy(bytes.data() + 4, &planes.num_cells, 4);
    std::memcpy(bytes.data() + 8, planes.values.data(), 2 * planes.values.size());
    out.Put("planes_fuzzer", absl::StrCat("planes-", p, ".bin"), bytes);
  }
}

void LeagueRequests(Writer& out) {
  std::vector<proto::LeagueRequest> requests(8);
  for (size_t i = 0; i < requests.size(); ++i) {
    requests[i].set_version(league::kLeagueProtocolVersion);
    requests[i].set_request_id(i + 1);
  }
  auto* reg = requests[0].mutable_register_checkpoint();
  reg->set_player_id("main");
  reg->set_policy_version(3);
  reg->set_config_hash("abc");
  reg->set_blob(std::string(100, 'w'));
  auto* anchor = requests[1].mutable_register_checkpoint();
  anchor->set_player_id("scripted:ice_miner");
  anchor->set_anchor(true);
  anchor->mutable_anchor_rating()->set_mu(25);
  anchor->mutable_anchor_rating()->set_sigma(1);
  auto* sample = requests[2].mutable_sample_opponent();
  sample->set_requester_id(0);
  sample->set_count(3);
  sample->set_mixture("0.5:pfsp_hard,0.5:paper");
  sample->set_include_anchors(true);
  auto* report = requests[3].mutable_report_result()->add_results();
  report->set_a(0);
  report->set_b(1);
  requests[4].mutable_get_checkpoint()->set_id(0);
  requests[4].mutable_get_checkpoint()->set_max_bytes(40);
  requests[5].mutable_list_pool();
  requests[6].mutable_leaderboard()->set_limit(5);
  requests[7].mutable_stats();
  std::string all;
  for (size_t i = 0; i < requests.size(); ++i) {
    const std::string bytes = requests[i].SerializeAsString();
    out.Put("league_request_fuzzer", absl::StrCat("request-", i, ".bin"), bytes);
    absl::StrAppend(&all, i == 0 ? "" : "\n--\n", bytes);
  }
  out.Put("league_request_fuzzer", "batch.bin", all);
}

void Configs(Writer& out, const std::vector<std::string>& files) {
  int k = 0;
  for (const std::string& file : files) {
    std::ifstream in(file);
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    out.Put("run_config_fuzzer", absl::StrCat("config-", k++, ".textproto"),
            text + "--set ppo.learning_rate=3e-4\n--set model.stage_channels=8,16\n"
                   "--set evaluation.anchors=idle,ice_miner\n");
  }
  proto::RunConfig c = *config::LoadRunConfig("", {});
  config::MaterializeDefaults(c);
  out.Put("run_config_fuzzer", "defaults.textproto", config::ToTextConfig(c));
}

}  // namespace
}  // namespace luxrl::fuzz

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: make_fuzz_seeds OUT_DIR [CONFIG.textproto]...\n");
    return 2;
  }
  luxrl::fuzz::Writer out(argv[1]);
  if (luxrl::fuzz::Segments(out) != 0) {
    std::fprintf(stderr, "make_fuzz_seeds: the rollout failed\n");
    return 1;
  }
  luxrl::fuzz::GamesAndJson(out);
  luxrl::fuzz::LeagueRequests(out);
  luxrl::fuzz::Configs(out, std::vector<std::string>(argv + 2, argv + argc));
  std::printf("make_fuzz_seeds: %d files in %s\n", out.written(), argv[1]);
  return 0;
}
