// lux_match: plays two agents against each other on a range of map seeds,
// each seed with both side assignments, and prints the results with a
// Wilson 95% interval.
//
//   lux_match --a SPEC --b SPEC [--games N] [--seeds FROM] [--threads T]
//             [--csv FILE] [--tb DIR] [--replay DIR]
//             [--png DIR [--every K] [--scale S]]
//             [--a_config FILE] [--b_config FILE] [--league ENDPOINT]
//             [--deterministic] [--progress auto|bar|lines|off]
//
// SPEC is a scripted agent's name (common/agents/scripted_agent.h), a
// checkpoint (its folder or model.pt; the run config is found beside it, as
// the learner leaves it, or given with --a_config / --b_config), or
// cmd:COMMAND, an agent process spoken to over the kits' stdin/stdout
// protocol as the official runner does (a new process per game; "{seed}" in
// COMMAND becomes the game's seed for that side, so
// cmd:"lux_agent --agent random --seed {seed}" plays as --a random does).
// league:ID is a league entry (with --league ENDPOINT): a scripted anchor
// plays as that agent, a checkpoint with the run config given by --a_config
// / --b_config (the league keeps only the config's hash).
// ensemble:CKPT,CKPT,... plays the checkpoints' averaged logits (one run's
// iterates, e.g. a BC run's epochs/epoch-NN/ckpt-N; the config is the first
// one's, or --a_config / --b_config, and every member must have its model).
// Networks sample their actions (seeded per game) unless --deterministic.
// --games N plays N games: seeds FROM, FROM+1, ... (default 0), A as player_0
// on even games and as player_1 on odd ones. --csv writes one row per game;
// --tb DIR the same per game as TensorBoard scalars (step = game; match/:
// seed, A's player, A's score, its running win rate with the Wilson bounds,
// turns, lichen and factories of both sides) in a new event file in DIR,
// written when every game is over;
// --replay DIR writes each game as DIR/game-G-seed-S.json in the official
// runner's replay format (the Lux Eye viewer opens it); --png DIR draws every
// K-th main-phase turn (and the last) of each game as
// DIR/game-G-seed-S/turn-TTTT.png (common/lux/render.h; S pixels a tile).
// Progress goes to stderr (--progress, common/util/progress.h): a bar on a
// terminal, else a line every 10 s.
// Exit codes: 0 done, 1 a game could not be played, 2 bad arguments.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "common/agents/kit_protocol.h"
#include "common/agents/match.h"
#include "common/agents/policy_agent.h"
#include "common/agents/scripted_agent.h"
#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/lux/render.h"
#include "common/metrics/event_writer.h"
#include "common/nn/policy_net.h"
#include "common/util/progress.h"
#include "league/anchors.h"
#include "league/client.h"
#include "torch/torch.h"

namespace luxrl::agents {
namespace {

struct Flags {
  std::string a, b, csv, tb, replay, a_config, b_config, png, league;
  int games = 20, threads = 1, every = 50, scale = 6;
  int64_t seeds = 0;
  bool deterministic = false;
  util::ProgressMode progress = util::ProgressMode::kAuto;
};

// What one side's SPEC names, resolved once (files read, league entry
// fetched); agents are then made per game from it.
struct Side {
  std::string spec;
  std::string scripted;    // a scripted agent (also a league anchor)
  std::string command;     // cmd:COMMAND
  std::string model_path;  // a checkpoint (an ensemble's first)
  std::vector<std::string> more_model_paths;  // an ensemble's others
  std::string weights;     // a league entry's checkpoint bytes
  std::optional<proto::RunConfig> config;
};

absl::StatusOr<proto::RunConfig> LoadConfig(const std::string& path) {
  return config::LoadRunConfig(path, {});
}

absl::StatusOr<Side> Resolve(const std::string& spec,
                             const std::string& config_path,
                             const std::string& league_endpoint) {
  Side side;
  side.spec = spec;
  const std::vector<std::string>& names = ScriptedAgentNames();
  if (std::find(names.begin(), names.end(), spec) != names.end()) {
    side.scripted = spec;
    return side;
  }
  if (absl::StartsWith(spec, "cmd:")) {
    side.command = spec.substr(4);
    if (side.command.empty()) {
      return absl::InvalidArgumentError("cmd: needs a command");
    }
    return side;
  }
  if (absl::StartsWith(spec, "league:")) {
    int64_t id = 0;
    if (!absl::SimpleAtoi(spec.substr(7), &id) || id < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("\"", spec, "\": league:ID needs an entry id"));
    }
    if (league_endpoint.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("\"", spec, "\" needs --league ENDPOINT"));
    }
    zmq::context_t context(1);
    league::ClientOptions o;
    o.endpoint = league_endpoint;
    absl::StatusOr<std::unique_ptr<league::LeagueClient>> client =
        league::LeagueClient::Connect(context, o);
    if (!client.ok()) return client.status();
    proto::EntryMsg entry;
    absl::StatusOr<std::string> blob = (*client)->GetCheckpoint(id, &entry);
    if (!blob.ok()) {
      return absl::Status(
          blob.status().code(),
          absl::StrCat("league entry ", id, " at ", league_endpoint, ": ",
                       blob.status().message()));
    }
    std::optional<std::string> agent =
        league::ScriptedAgentOfPlayerId(entry.player_id());
    if (entry.anchor() && agent.has_value()) {
      if (std::find(names.begin(), names.end(), *agent) == names.end()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "league entry ", id,
            " is the anchor of an unknown scripted agent \"", *agent, "\""));
      }
      side.scripted = *agent;
      return side;
    }
    if (blob->empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("league entry ", id, " (", entry.player_id(),
                       ") has no checkpoint to play"));
    }
    if (config_path.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("league entry ", id,
                       " needs its run's config (--a_config or "
                       "--b_config; the league keeps only its hash)"));
    }
    absl::StatusOr<proto::RunConfig> config = LoadConfig(config_path);
    if (!config.ok()) return config.status();
    side.config = *config;
    side.weights = *std::move(blob);
    return side;
  }
  PolicyAgentOptions o;
  absl::Status resolved = ResolvePolicySpec(spec, config_path, &o);
  if (absl::IsNotFound(resolved) && config_path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "\"", spec, "\" is no scripted agent (", absl::StrJoin(names, ", "),
        ") and no checkpoint with a config: ", resolved.message()));
  }
  if (!resolved.ok()) return resolved;
  side.config = std::move(o.config);
  side.model_path = std::move(o.model_path);
  side.more_model_paths = std::move(o.more_model_paths);
  return side;
}

// One game's agent of a resolved side, seeded for that game ("{seed}" in a
// command becomes the seed).
absl::StatusOr<std::unique_ptr<Agent>> MakeAgent(const Side& side,
                                                 bool deterministic,
                                                 uint64_t seed) {
  if (!side.scripted.empty()) return MakeScriptedAgent(side.scripted, seed);
  if (!side.command.empty()) {
    ExternalAgentOptions o;
    o.command =
        absl::StrReplaceAll(side.command, {{"{seed}", absl::StrCat(seed)}});
    o.name = side.command;
    return std::make_unique<ExternalAgent>(o);
  }
  PolicyAgentOptions o;
  o.model_path = side.model_path;
  o.more_model_paths = side.more_model_paths;
  o.name = side.spec;
  o.config = *side.config;
  o.deterministic = deterministic;
  o.seed = seed;
  if (side.weights.empty()) return MakePolicyAgent(o);
  absl::StatusOr<nn::ModelShape> shape = config::ModelShapeOf(*side.config);
  if (!shape.ok()) return shape.status();
  nn::PolicyNet net(*shape);
  if (absl::Status s = nn::DeserializeWeights(net, side.weights); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(
        side.spec,
        ": its checkpoint does not fit the config's model: ", s.message()));
  }
  return MakePolicyAgentOfNet(std::move(net), o);
}

bool Parse(int argc, char** argv, Flags& f, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    const auto text = [&](const char* name, std::string* out) {
      return config::ConsumeFlag(argc, argv, i, name, out, error);
    };
    const auto number = [&](const char* name, auto* out, int64_t lo,
                            int64_t hi) {
      int64_t n = 0;
      if (!config::ConsumeIntFlag(argc, argv, i, name, lo, hi, &n, error)) {
        return false;
      }
      *out = static_cast<std::remove_pointer_t<decltype(out)>>(n);
      return true;
    };
    if (std::string(argv[i]) == "--deterministic") {
      f.deterministic = true;
    } else if (util::ConsumeProgressFlag(argc, argv, i, &f.progress, error) ||
               text("--a", &f.a) || text("--b", &f.b) ||
               text("--csv", &f.csv) || text("--tb", &f.tb) ||
               text("--replay", &f.replay) || text("--a_config", &f.a_config) ||
               text("--b_config", &f.b_config) || text("--png", &f.png) ||
               text("--league", &f.league) ||
               number("--every", &f.every, 1, 1000) ||
               number("--scale", &f.scale, 1, lux::kMaxRenderScale) ||
               number("--games", &f.games, 1, 1000000) ||
               number("--threads", &f.threads, 1, 256) ||
               number("--seeds", &f.seeds, 0, int64_t{1} << 40)) {
    } else {
      *error = std::string("unknown argument ") + argv[i];
    }
    if (!error->empty()) return false;
  }
  if (f.a.empty() || f.b.empty()) {
    *error = "--a and --b are required";
    return false;
  }
  return true;
}

struct Played {
  int64_t seed = 0;
  bool a_first = true;
  absl::StatusOr<GameOutcome> outcome;
  std::string write_error;
  std::string agent_errors;  // why an external agent failed
};

void PrintUsage(FILE* out) {
  std::fprintf(
      out,
      "usage: lux_match --a SPEC --b SPEC [--games N] [--seeds FROM] "
      "[--threads T] [--csv FILE] [--tb DIR] [--a_config F] [--b_config F] "
      "[--replay DIR] [--png DIR [--every K] [--scale S]] "
      "[--league ENDPOINT] [--deterministic] [--progress MODE]\n  %s\n",
      util::kProgressFlagHelp);
}

int Main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      PrintUsage(stdout);
      return 0;
    }
  }
  Flags flags;
  std::string error;
  if (!Parse(argc, argv, flags, &error)) {
    std::fprintf(stderr, "lux_match: %s\n", error.c_str());
    PrintUsage(stderr);
    return 2;
  }
  // One torch thread per game thread.
  at::set_num_threads(1);
  Side sides[2];
  for (int side = 0; side < 2; ++side) {
    absl::StatusOr<Side> resolved =
        Resolve(side == 0 ? flags.a : flags.b,
                side == 0 ? flags.a_config : flags.b_config, flags.league);
    absl::StatusOr<std::unique_ptr<Agent>> probe =
        resolved.ok()
            ? MakeAgent(*resolved, flags.deterministic, 0)
            : absl::StatusOr<std::unique_ptr<Agent>>(resolved.status());
    if (!probe.ok()) {
      std::fprintf(stderr, "lux_match: %s\n",
                   std::string(probe.status().message()).c_str());
      return 2;
    }
    sides[side] = *std::move(resolved);
  }
  for (const std::string& dir : {flags.replay, flags.png}) {
    if (dir.empty()) continue;
    std::error_code made;
    std::filesystem::create_directories(dir, made);
    if (made) {
      std::fprintf(stderr, "lux_match: cannot create %s: %s\n", dir.c_str(),
                   made.message().c_str());
      return 1;
    }
  }
  // Opened before the games, so that a bad folder costs no games.
  std::unique_ptr<metrics::EventWriter> events;
  if (!flags.tb.empty()) {
    absl::StatusOr<std::unique_ptr<metrics::EventWriter>> opened =
        metrics::EventWriter::Open(flags.tb);
    if (!opened.ok()) {
      std::fprintf(stderr, "lux_match: --tb: %s\n",
                   opened.status().ToString().c_str());
      return 1;
    }
    events = *std::move(opened);
  }
  util::Progress progress("lux_match", flags.games, "games", flags.progress);
  std::vector<Played> games(static_cast<size_t>(flags.games));
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int g = next++; g < flags.games; g = next++) {
      Played& p = games[static_cast<size_t>(g)];
      p.seed = flags.seeds + g / 2;
      p.a_first = g % 2 == 0;
      // Agents seeded by the game: reproducible whatever the threads (made
      // once above; a second load of the model cannot fail differently).
      std::unique_ptr<Agent> a =
          *MakeAgent(sides[0], flags.deterministic, 2 * g + 1);
      std::unique_ptr<Agent> b =
          *MakeAgent(sides[1], flags.deterministic, 2 * g + 2);
      nlohmann::ordered_json replay;
      nlohmann::ordered_json* out = flags.replay.empty() ? nullptr : &replay;
      std::function<void(const lux::Game&)> draw;
      if (!flags.png.empty()) {
        const std::string frames =
            absl::StrCat(flags.png, "/game-", g, "-seed-", p.seed);
        std::error_code ignored;
        std::filesystem::create_directories(frames, ignored);
        draw = [&, frames](const lux::Game& game) {
          const int turn = game.state().real_env_steps();
          if (turn < 0 || (turn % flags.every != 0 && !game.done())) return;
          absl::Status written = lux::WriteStatePng(
              game.state(), absl::StrFormat("%s/turn-%04d.png", frames, turn),
              flags.scale);
          if (!written.ok() && p.write_error.empty()) {
            p.write_error = std::string(written.message());
          }
        };
      }
      p.outcome = p.a_first
                      ? PlayGame(lux::EnvConfig(), p.seed, *a, *b, out, draw)
                      : PlayGame(lux::EnvConfig(), p.seed, *b, *a, out, draw);
      for (Agent* agent : {a.get(), b.get()}) {
        const auto* external = dynamic_cast<const ExternalAgent*>(agent);
        if (external != nullptr && !external->last_error().empty()) {
          p.agent_errors += external->last_error() + "\n";
        }
      }
      if (out != nullptr && p.outcome.ok()) {
        const std::string path =
            absl::StrCat(flags.replay, "/game-", g, "-seed-", p.seed, ".json");
        std::ofstream file(path);
        file << replay.dump() << "\n";
        if (!file) p.write_error = "cannot write " + path;
      }
      progress.Add(1);
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < std::min(flags.threads, flags.games); ++t) {
    threads.emplace_back(worker);
  }
  for (std::thread& t : threads) t.join();
  progress.Finish();

  std::ofstream csv;
  if (!flags.csv.empty()) {
    csv.open(flags.csv);
    if (!csv) {
      std::fprintf(stderr, "lux_match: cannot write %s\n", flags.csv.c_str());
      return 1;
    }
    csv << "game,seed,a_player,winner_agent,turns,a_lichen,b_lichen,"
           "a_factories,b_factories\n";
  }
  int wins = 0, draws = 0, losses = 0;
  double turns = 0, lichen[2] = {0, 0}, factories[2] = {0, 0};
  // Games that a ends with a factory alive (the issue-17 survival goal):
  // all, and those that went the full length.
  int survived = 0, survived_full_length = 0;
  const int full_length = lux::EnvConfig().max_episode_length;
  for (size_t g = 0; g < games.size(); ++g) {
    const Played& p = games[g];
    if (!p.outcome.ok()) {
      std::fprintf(stderr, "lux_match: seed %lld: %s\n",
                   static_cast<long long>(p.seed),
                   p.outcome.status().ToString().c_str());
      return 1;
    }
    if (!p.write_error.empty()) {
      std::fprintf(stderr, "lux_match: %s\n", p.write_error.c_str());
      return 1;
    }
    if (!p.agent_errors.empty()) {
      std::fprintf(stderr, "lux_match: game %zu (seed %lld): %s", g,
                   static_cast<long long>(p.seed), p.agent_errors.c_str());
    }
    const GameOutcome& o = *p.outcome;
    const int a = p.a_first ? 0 : 1, b = 1 - a;
    const char* winner = o.winner == -1 ? "draw" : o.winner == a ? "a" : "b";
    if (o.winner == -1) {
      ++draws;
    } else if (o.winner == a) {
      ++wins;
    } else {
      ++losses;
    }
    turns += o.turns;
    lichen[0] += static_cast<double>(o.lichen[a]);
    lichen[1] += static_cast<double>(o.lichen[b]);
    factories[0] += o.factories[a];
    if (o.factories[a] > 0 && !o.failed[a]) {
      ++survived;
      if (o.turns >= full_length) {
        ++survived_full_length;
      }
    }
    factories[1] += o.factories[b];
    if (csv.is_open()) {
      csv << g << "," << p.seed << "," << a << "," << winner << "," << o.turns
          << "," << o.lichen[a] << "," << o.lichen[b] << "," << o.factories[a]
          << "," << o.factories[b] << "\n";
    }
    if (events != nullptr) {
      const double played = static_cast<double>(g + 1);
      const double score_so_far = wins + 0.5 * draws;
      const Interval so_far = WilsonInterval(score_so_far, played);
      const double a_score = o.winner == -1 ? 0.5 : o.winner == a ? 1.0 : 0.0;
      const absl::Status written = events->WriteScalars(
          static_cast<int64_t>(g),
          {{"match/seed", static_cast<double>(p.seed)},
           {"match/a_player", static_cast<double>(a)},
           {"match/a_score", a_score},
           {"match/a_win_rate", score_so_far / played},
           {"match/a_win_rate_low", so_far.low},
           {"match/a_win_rate_high", so_far.high},
           {"match/turns", static_cast<double>(o.turns)},
           {"match/a_lichen", static_cast<double>(o.lichen[a])},
           {"match/b_lichen", static_cast<double>(o.lichen[b])},
           {"match/a_factories", static_cast<double>(o.factories[a])},
           {"match/b_factories", static_cast<double>(o.factories[b])}});
      if (!written.ok()) {
        std::fprintf(stderr, "lux_match: %s\n", written.ToString().c_str());
        return 1;
      }
    }
  }
  const double n = static_cast<double>(games.size());
  const double score = wins + 0.5 * draws;
  const Interval ci = WilsonInterval(score, n);
  std::printf("%s vs %s: %d games (seeds %lld..%lld, both sides)\n",
              flags.a.c_str(), flags.b.c_str(), flags.games,
              static_cast<long long>(flags.seeds),
              static_cast<long long>(flags.seeds + (flags.games - 1) / 2));
  std::printf("  wins %d  draws %d  losses %d\n", wins, draws, losses);
  std::printf("  win rate %.3f  (Wilson 95%%: %.3f - %.3f; draws count half)\n",
              score / n, ci.low, ci.high);
  std::printf(
      "  mean turns %.1f | final lichen %s %.1f, %s %.1f | factories "
      "alive %s %.2f, %s %.2f\n",
      turns / n, flags.a.c_str(), lichen[0] / n, flags.b.c_str(), lichen[1] / n,
      flags.a.c_str(), factories[0] / n, flags.b.c_str(), factories[1] / n);
  const Interval survival = WilsonInterval(survived, n);
  std::printf(
      "  %s survived %d of %d games (%.3f, Wilson 95%%: %.3f - %.3f; a "
      "factory alive at the end), %d of them to turn %d\n",
      flags.a.c_str(), survived, flags.games, survived / n, survival.low,
      survival.high, survived_full_length, full_length);
  return 0;
}

}  // namespace
}  // namespace luxrl::agents

int main(int argc, char** argv) { return luxrl::agents::Main(argc, argv); }
