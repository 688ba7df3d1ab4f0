// The command-line tools as processes: lux_trace_check and lux_map --check on
// broken input exit with their error codes and a message (never abort (134)
// or pass); lux_match, lux_agent and deploy/package_agent.sh play games.
#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "common/lux/testing/gzip_files.h"
#include "common/lux/trace.h"
#include "common/metrics/testing/event_file_reader.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/shared_data.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::lux::testing::GzipLines;
using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::RunProcess;
using ::luxrl::testing::Subprocess;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::Not;
using ::testing::Pair;

TEST(LuxTraceCheckProcessTest, WrongTypedHeaderIsAnErrorNotAnAbort) {
  ScopedTestFolder folder;
  const std::string path = folder.Write(
      "format.jsonl.gz",
      GzipLines({R"({"format": 5, "env_cfg": {}})", R"({"t": 0, "obs": {}})"}));
  const ProcessResult r = RunProcess({LUX_TRACE_CHECK_BIN, path});
  EXPECT_EQ(r.signal, 0) << r;
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_EQ(r.out,
            "ERROR " + path + ": line 1: format is 5, not \"lux-s2-trace/1\"\n")
      << r;
  EXPECT_THAT(r.err, HasSubstr("0 of 1 files OK")) << r;
}

TEST(LuxTraceCheckProcessTest, WrongTypedStepFieldIsAnError) {
  ScopedTestFolder folder;
  const std::string path = folder.Write(
      "seed.jsonl.gz",
      GzipLines({R"({"format": "lux-s2-trace/1", "env_cfg": {}, "seed": "x"})",
                 R"({"t": 0, "obs": {}})"}));
  const ProcessResult r = RunProcess({LUX_TRACE_CHECK_BIN, path});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.out, HasSubstr("line 1: seed is not an integer")) << r;
}

TEST(LuxMapCheckProcessTest, WrongTypedFieldIsAnErrorNotAnAbort) {
  ScopedTestFolder folder;
  const std::string path =
      folder.Write("maps.jsonl.gz", GzipLines({R"({"seed": 1, "board_seed": 2,)"
                                               R"( "map_type": 5})"}));
  const ProcessResult r = RunProcess({LUX_MAP_BIN, "--check", path});
  EXPECT_EQ(r.signal, 0) << r;
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr(path + " line 1: map_type is not a string"))
      << r;
  EXPECT_THAT(r.out, IsEmpty()) << r;
}

// The first record of the official corpus, alone, and cut from a two-record
// file exactly where its line ends: zlib's end-of-stream error is the only
// sign of the cut, and lux_map printed "1 of 1 seeds match exactly".
TEST(LuxMapCheckProcessTest, CorpusCutAtALineBoundaryIsRefused) {
  ScopedTestFolder folder;
  const std::string corpus =
      shared_data::SharedPath("conformance/lux/maps-public.jsonl.gz");
  LUXRL_SKIP_OR_FAIL_IF_MISSING(corpus, "map corpus");
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> lines,
                       lux::ReadGzipLines(corpus));
  ASSERT_GE(lines.size(), 2u);
  std::vector<size_t> ends;
  const std::string gz = GzipLines({lines[0], lines[1]}, &ends);

  const std::string whole = folder.Write("whole.jsonl.gz", gz);
  ProcessResult r = RunProcess({LUX_MAP_BIN, "--check", whole});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("2 of 2 seeds match exactly")) << r;

  const std::string cut = folder.Write("cut.jsonl.gz", gz.substr(0, ends[0]));
  r = RunProcess({LUX_MAP_BIN, "--check", cut});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, AllOf(HasSubstr(cut), HasSubstr("truncated"))) << r;
  EXPECT_THAT(r.out, IsEmpty()) << r;
}

// lux_match plays both side assignments per seed, counts and prints the
// result with its interval, writes one CSV row per game, and refuses an
// unknown agent with exit code 2.
TEST(LuxMatchProcessTest, PlaysBothSidesAndCountsTheGames) {
  ScopedTestFolder folder;
  const std::string csv = folder.path() + "/games.csv";
  const std::string replays = folder.path() + "/replays";
  const std::string frames = folder.path() + "/frames";
  const std::string tb = folder.path() + "/tb";
  ProcessResult r = RunProcess(
      {LUX_MATCH_BIN, "--a",     "ice_miner", "--b",       "idle",  "--games",
       "4",           "--seeds", "3",         "--threads", "2",     "--csv",
       csv,           "--tb",    tb,          "--replay",  replays, "--png",
       frames,        "--every", "60",        "--scale",   "2"});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("ice_miner vs idle: 4 games (seeds 3..4, both "
                               "sides)"))
      << r;
  EXPECT_THAT(r.out, HasSubstr("wins 4  draws 0  losses 0")) << r;
  EXPECT_THAT(r.out, HasSubstr("Wilson 95%: 0.510 - 1.000")) << r;
  // idle's factories die of thirst near turn 150, which ends the games.
  EXPECT_THAT(r.out, HasSubstr("ice_miner survived 4 of 4 games (1.000, "
                               "Wilson 95%: 0.510 - 1.000; a factory alive at "
                               "the end), 0 of them to turn 1000"))
      << r;
  std::ifstream in(csv);
  std::string line;
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_THAT(rows[1], ::testing::StartsWith("0,3,0,a,"));
  EXPECT_THAT(rows[2], ::testing::StartsWith("1,3,1,a,"));
  // The games as TensorBoard scalars, one event per game.
  auto scalars = metrics::testing::ScalarsInFolder(tb);
  for (const char* tag : {"match/a_score", "match/a_win_rate_low",
                          "match/turns", "match/b_factories", "match/seed"}) {
    ASSERT_EQ(scalars.count(tag), 1u) << tag;
  }
  EXPECT_THAT(scalars["match/seed"], ElementsAre(Pair(0, 3.0f), Pair(1, 3.0f),
                                                 Pair(2, 4.0f), Pair(3, 4.0f)));
  EXPECT_THAT(
      scalars.at("match/a_score"),
      ElementsAre(Pair(0, 1.0f), Pair(1, 1.0f), Pair(2, 1.0f), Pair(3, 1.0f)));
  ASSERT_EQ(scalars.at("match/a_win_rate_low").size(), 4u);
  EXPECT_NEAR(scalars.at("match/a_win_rate_low")[3].second, 0.510, 0.0005);
  EXPECT_EQ(scalars.at("match/turns").size(), 4u);
  EXPECT_EQ(scalars.at("match/b_factories").size(), 4u);
  // One replay per game, in the runner's format (agents_test replays one).
  for (const char* name : {"game-0-seed-3.json", "game-1-seed-3.json",
                           "game-2-seed-4.json", "game-3-seed-4.json"}) {
    std::ifstream replay(replays + "/" + name);
    std::string text((std::istreambuf_iterator<char>(replay)), {});
    EXPECT_THAT(text, ::testing::StartsWith("{\"observations\":[")) << name;
    EXPECT_THAT(text, HasSubstr("\"metadata\":{\"seed\":")) << name;
  }
  // Frames of turns 0, 60, 120, ... and the last turn of every game.
  for (int g = 0; g < 4; ++g) {
    const std::string dir =
        absl::StrCat(frames, "/game-", g, "-seed-", 3 + g / 2);
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    ASSERT_GE(names.size(), 3u) << dir;
    EXPECT_EQ(names[0], "turn-0000.png");
    EXPECT_EQ(names[1], "turn-0060.png");
    std::ifstream png(dir + "/" + names[0], std::ios::binary);
    std::string head(8, '\0');
    png.read(head.data(), 8);
    EXPECT_EQ(head, "\x89PNG\r\n\x1a\n");
  }

  r = RunProcess({LUX_MATCH_BIN, "--a", "genius", "--b", "idle"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, AllOf(HasSubstr("\"genius\" is no scripted agent "
                                     "(random, idle, ice_miner"),
                           HasSubstr("and no checkpoint")))
      << r;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << path;
  return j;
}

// The replay of one deterministic lux_match game of `spec` (as player_0)
// against `opponent` on map seed 9, written to `dir`.
nlohmann::json ReplayOfSeed9(const std::string& spec,
                             const std::string& opponent,
                             const std::string& dir) {
  const ProcessResult m =
      RunProcess({LUX_MATCH_BIN, "--a", spec, "--b", opponent, "--games", "1",
                  "--seeds", "9", "--deterministic", "--replay", dir});
  EXPECT_EQ(m.exit_code, 0) << m;
  EXPECT_THAT(m.err, Not(HasSubstr("lux_match: game"))) << m;
  return ReadJson(dir + "/game-0-seed-9.json");
}

// A checkpoint as train_local leaves it: one update of a tiny network.
std::string TrainTinyCheckpoint(const std::string& run_dir,
                                const std::string& seed = "1") {
  std::vector<std::string> args = {TRAIN_LOCAL_BIN, "--config",
                                   LUXRL_REPO_DIR
                                   "/deploy/configs/small.textproto"};
  for (const std::string& setting :
       {std::string("max_updates=1"), "env.seed=" + seed,
        std::string("env.num_envs=2"), std::string("env.num_threads=1"),
        std::string("ppo.num_steps=8"), std::string("ppo.minibatch_size=16"),
        std::string("ppo.update_epochs=1"),
        std::string("model.stage_channels=4"),
        std::string("model.blocks_per_stage=1"),
        std::string("model.head_hidden=8"),
        std::string("model.critic_hidden=8"), std::string("torch_threads=1"),
        "logging.run_dir=" + run_dir}) {
    args.push_back("--set");
    args.push_back(setting);
  }
  const ProcessResult r = RunProcess(args);
  EXPECT_EQ(r.exit_code, 0) << r;
  return run_dir + "/checkpoints/ckpt-00000001";
}

// lux_agent behind lux_match's cmd: SPEC plays over the kits' protocol (a
// process per game, JSON lines on its stdin and stdout) exactly the games
// the same agent plays in process: every observation and every action of
// the written replays are equal. For a scripted agent, a checkpoint and an
// ensemble of two (the same seeds: {seed} passes lux_match's per-game seed).
TEST(LuxAgentProcessTest, GamesThroughTheProtocolEqualGamesInProcess) {
  ScopedTestFolder folder;
  const std::string ckpt = TrainTinyCheckpoint(folder.path() + "/run");
  const std::string other = TrainTinyCheckpoint(folder.path() + "/run2", "2");
  const auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  ASSERT_NE(bytes(ckpt + "/model.pt"), bytes(other + "/model.pt"));
  const std::string ensemble = "ensemble:" + ckpt + "," + other;
  const std::string agent = LUX_AGENT_BIN;
  struct Pair {
    std::string in_process, external, opponent;
  };
  for (const Pair& pair :
       {Pair{"random", "cmd:" + agent + " --agent random --seed {seed}",
             "ice_miner"},
        Pair{ckpt, "cmd:" + agent + " --model " + ckpt + " --seed {seed}",
             "random"},
        Pair{ensemble,
             "cmd:" + agent + " --model " + ensemble + " --seed {seed}",
             "random"}}) {
    SCOPED_TRACE(pair.in_process);
    const std::string mine = folder.path() + "/in_process";
    const std::string theirs = folder.path() + "/external";
    std::filesystem::remove_all(mine);
    std::filesystem::remove_all(theirs);
    ProcessResult r =
        RunProcess({LUX_MATCH_BIN, "--a", pair.in_process, "--b", pair.opponent,
                    "--games", "2", "--seeds", "5", "--replay", mine});
    ASSERT_EQ(r.exit_code, 0) << r;
    r = RunProcess({LUX_MATCH_BIN, "--a", pair.external, "--b", pair.opponent,
                    "--games", "2", "--seeds", "5", "--replay", theirs});
    ASSERT_EQ(r.exit_code, 0) << r;
    EXPECT_THAT(r.err, Not(HasSubstr("lux_match: game"))) << r;
    for (const char* name : {"game-0-seed-5.json", "game-1-seed-5.json"}) {
      SCOPED_TRACE(name);
      const nlohmann::json a = ReadJson(mine + "/" + name);
      const nlohmann::json b = ReadJson(theirs + "/" + name);
      ASSERT_TRUE(a.contains("actions") && b.contains("actions"));
      EXPECT_GT(a["actions"].size(), 20u);
      EXPECT_EQ(a["actions"], b["actions"]);
      EXPECT_EQ(a["observations"], b["observations"]);
    }
  }
}

// ensemble:CKPT,... plays the members' averaged logits: a checkpoint with
// itself plays exactly the games of the checkpoint alone; no members, a
// missing member and a member of another model are clear errors.
TEST(LuxMatchProcessTest, PlaysAnEnsembleOfCheckpoints) {
  ScopedTestFolder folder;
  const std::string ckpt = TrainTinyCheckpoint(folder.path() + "/run");
  const auto play = [&](const std::string& spec, const std::string& replays) {
    return RunProcess({LUX_MATCH_BIN, "--a", spec, "--b", "random", "--games",
                       "2", "--seeds", "5", "--deterministic", "--replay",
                       replays});
  };
  ProcessResult r = play(ckpt, folder.path() + "/alone");
  ASSERT_EQ(r.exit_code, 0) << r;
  r = play("ensemble:" + ckpt + "," + ckpt, folder.path() + "/twice");
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("ensemble:" + ckpt + "," + ckpt + " vs random"))
      << r;
  for (const char* name : {"game-0-seed-5.json", "game-1-seed-5.json"}) {
    const nlohmann::json a = ReadJson(folder.path() + "/alone/" + name);
    const nlohmann::json b = ReadJson(folder.path() + "/twice/" + name);
    ASSERT_TRUE(a.contains("actions")) << name;
    EXPECT_EQ(a["actions"], b["actions"]) << name;
  }

  r = play("ensemble:", folder.path() + "/none");
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("ensemble: needs checkpoints")) << r;
  const std::string missing = folder.path() + "/run/checkpoints/ckpt-9";
  r = play("ensemble:" + ckpt + "," + missing, folder.path() + "/missing");
  EXPECT_NE(r.exit_code, 0) << r;
  EXPECT_THAT(r.err, HasSubstr(missing)) << r;
  // The same weights under a config of another model.
  const std::string other = folder.path() + "/other";
  std::filesystem::create_directories(other + "/checkpoints");
  std::filesystem::copy(ckpt, other + "/checkpoints/ckpt-00000001");
  std::ifstream in(folder.path() + "/run/config.textproto");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  ASSERT_THAT(text, HasSubstr("head_hidden: 8"));
  std::ofstream(other + "/config.textproto")
      << absl::StrReplaceAll(text, {{"head_hidden: 8", "head_hidden: 16"}});
  r = play("ensemble:" + ckpt + "," + other + "/checkpoints/ckpt-00000001",
           folder.path() + "/mixed");
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("is another model")) << r;
}

// average_weights writes a run whose checkpoint lux_match plays: the mean of
// a checkpoint and itself plays exactly its games. A used folder, a missing
// member and bad arguments get clear errors.
TEST(AverageWeightsProcessTest, WritesARunThatPlays) {
  ScopedTestFolder folder;
  const std::string ckpt = TrainTinyCheckpoint(folder.path() + "/run");
  const std::string other = TrainTinyCheckpoint(folder.path() + "/run2", "2");
  const std::string same = folder.path() + "/same";
  ProcessResult r = RunProcess(
      {AVERAGE_WEIGHTS_BIN, "--out", same, ckpt, ckpt + "/model.pt"});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("registered in " + same + "/league as entry 0"))
      << r;
  const auto play = [&](const std::string& spec, const std::string& replays) {
    return RunProcess({LUX_MATCH_BIN, "--a", spec, "--b", "random", "--games",
                       "1", "--seeds", "3", "--deterministic", "--replay",
                       replays});
  };
  ASSERT_EQ(play(ckpt, folder.path() + "/r0").exit_code, 0);
  r = play(same + "/checkpoints/ckpt-00000000", folder.path() + "/r1");
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(ReadJson(folder.path() + "/r1/game-0-seed-3.json")["actions"],
            ReadJson(folder.path() + "/r0/game-0-seed-3.json")["actions"]);
  const std::string mean = folder.path() + "/mean";
  r = RunProcess({AVERAGE_WEIGHTS_BIN, "--out", mean, ckpt, other});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(play(mean + "/checkpoints/ckpt-00000000", folder.path() + "/r2")
                .exit_code,
            0);

  r = RunProcess({AVERAGE_WEIGHTS_BIN, "--out", mean, ckpt, other});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr("already holds a checkpoint")) << r;
  const std::string missing = folder.path() + "/run/checkpoints/ckpt-9";
  r = RunProcess(
      {AVERAGE_WEIGHTS_BIN, "--out", folder.path() + "/m", ckpt, missing});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr(missing)) << r;
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--out", folder.path() + "/x", ckpt},
        std::vector<std::string>{ckpt, other},
        std::vector<std::string>{"--out", folder.path() + "/x", "--nope", ckpt,
                                 other}}) {
    std::vector<std::string> argv = {AVERAGE_WEIGHTS_BIN};
    argv.insert(argv.end(), bad.begin(), bad.end());
    r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 2) << r;
    EXPECT_THAT(r.err, HasSubstr("usage: average_weights")) << r;
  }
  EXPECT_FALSE(std::filesystem::exists(folder.path() + "/x"));
}

// lux_agent on input that is not the protocol: a clear line on stderr and
// the no-op answer {}, one line per input line, and exit 0 at the end of
// input; bad arguments exit 2.
TEST(LuxAgentProcessTest, BadInputGetsAnswersAndBadArgumentsExit2) {
  const std::string agent = LUX_AGENT_BIN;
  ProcessResult r =
      RunProcess({"sh", "-c",
                  "printf 'garbage\\n{\"step\": 3, \"player\": \"player_0\", "
                  "\"obs\": {}}\\n' | " +
                      agent + " --agent idle"});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(r.out, "{}\n{}\n") << r;
  EXPECT_THAT(r.err, HasSubstr("not a JSON object")) << r;
  EXPECT_THAT(r.err, HasSubstr("before the full observation")) << r;
  r = RunProcess({agent, "--agent", "genius"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("genius")) << r;
  r = RunProcess({agent});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("usage: lux_agent")) << r;
  r = RunProcess({agent, "--model", "/nonexistent/ckpt-1"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("/nonexistent/ckpt-1")) << r;
  r = RunProcess({agent, "--model", "ensemble:"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("ensemble: needs checkpoints")) << r;
}

// lux_match plays league entries (league:ID with --league): a scripted
// anchor as its agent, a checkpoint entry with the run config given beside
// it (the same games as the checkpoint file); bad entries exit 2.
TEST(LuxMatchProcessTest, PlaysLeagueEntries) {
  ScopedTestFolder folder;
  const std::string ckpt = TrainTinyCheckpoint(folder.path() + "/run");
  std::unique_ptr<Subprocess> server = Subprocess::Start(
      {LEAGUE_SERVER_BIN, "--league_dir", folder.path() + "/league",
       "--endpoint", "tcp://127.0.0.1:0"});
  ASSERT_NE(server, nullptr);
  const std::optional<std::string> serving =
      server->ReadStdoutUntil("league_server: serving");
  ASSERT_TRUE(serving.has_value());
  const size_t on = serving->find(" on ") + 4;
  const std::string endpoint = serving->substr(on, serving->find(' ', on) - on);
  const auto registered = [&](const std::vector<std::string>& args) {
    std::vector<std::string> argv = {LEAGUE_CTL_BIN, "--endpoint", endpoint,
                                     "register"};
    argv.insert(argv.end(), args.begin(), args.end());
    const ProcessResult r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 0) << r;
    return std::string(absl::StripAsciiWhitespace(r.out));
  };
  const std::string net_id = registered(
      {"--player", "main", "--version", "1", "--blob", ckpt + "/model.pt"});
  const std::string anchor_id =
      registered({"--player", "scripted:ice_miner", "--version", "0",
                  "--anchor", "--mu", "25", "--sigma", "1"});
  const auto summary = [](const std::string& out) {
    return out.substr(out.find('\n'));  // without the names line
  };
  ProcessResult by_name = RunProcess(
      {LUX_MATCH_BIN, "--a", "ice_miner", "--b", "idle", "--games", "2"});
  ProcessResult by_entry =
      RunProcess({LUX_MATCH_BIN, "--league", endpoint, "--a",
                  "league:" + anchor_id, "--b", "idle", "--games", "2"});
  ASSERT_EQ(by_entry.exit_code, 0) << by_entry;
  EXPECT_EQ(summary(absl::StrReplaceAll(
                by_entry.out, {{"league:" + anchor_id, "ice_miner"}})),
            summary(by_name.out));
  const std::string config = folder.path() + "/run/config.textproto";
  ASSERT_EQ(RunProcess({LUX_MATCH_BIN, "--a", ckpt, "--b", "random", "--games",
                        "1", "--replay", folder.path() + "/r0"})
                .exit_code,
            0);
  by_entry =
      RunProcess({LUX_MATCH_BIN, "--league", endpoint, "--a",
                  "league:" + net_id, "--a_config", config, "--b", "random",
                  "--games", "1", "--replay", folder.path() + "/r1"});
  ASSERT_EQ(by_entry.exit_code, 0) << by_entry;
  EXPECT_EQ(ReadJson(folder.path() + "/r1/game-0-seed-0.json")["actions"],
            ReadJson(folder.path() + "/r0/game-0-seed-0.json")["actions"]);

  ProcessResult r = RunProcess({LUX_MATCH_BIN, "--league", endpoint, "--a",
                                "league:" + net_id, "--b", "idle"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("needs its run's config")) << r;
  r = RunProcess({LUX_MATCH_BIN, "--league", endpoint, "--a", "league:999",
                  "--b", "idle"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("league entry 999")) << r;
  r = RunProcess({LUX_MATCH_BIN, "--a", "league:1", "--b", "idle"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("needs --league ENDPOINT")) << r;
  server->Signal(SIGTERM);
  EXPECT_EQ(server->Wait().exit_code, 0);
}

// deploy/evaluate.sh plays an agent against each opponent with lux_match
// and prints one table row per opponent (record, win rate and survival with
// their intervals), keeping each match's output; bad arguments exit 2.
TEST(EvaluateScriptTest, PrintsARowPerOpponentAndKeepsTheLogs) {
  ScopedTestFolder folder;
  const std::string script = LUXRL_REPO_DIR "/deploy/evaluate.sh";
  const std::string out = folder.path() + "/eval";
  const std::string build = "LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR;
  ProcessResult r = RunProcess({"env", build, "bash", script, "ice_miner",
                                "--games", "2", "--opponents", "idle,random",
                                "--threads", "1", "--out", out});
  EXPECT_EQ(r.exit_code, 0) << r;
  // 2 of 2 won and survived: Wilson 95% from 0.342.
  EXPECT_THAT(r.out, HasSubstr("| idle           |     2 | 2-0-0     | 1.000 "
                               "[0.342, 1.000]  | 1.000 [0.342, 1.000]  |"))
      << r;
  EXPECT_THAT(r.out, HasSubstr("| random         |     2 | 2-0-0     |")) << r;
  for (const char* name : {"vs_idle.txt", "vs_idle.csv", "vs_random.txt"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/" + name)) << name;
  }
  r = RunProcess({"env", build, "bash", script, "ice_miner", "--games", "x"});
  EXPECT_EQ(r.exit_code, 2) << r;
  r = RunProcess({"env", build, "bash", script, "nobody", "--games", "1",
                  "--opponents", "idle", "--out", out});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr("lux_match against idle failed")) << r;
}

// deploy/package_agent.sh packs a checkpoint with lux_agent and every
// library it loads; the unpacked submission plays as the runner starts it
// (`python main.py` in its folder) and as Kaggle does (main.agent_fn called
// per step), the same game as the checkpoint in process (deterministic).
TEST(PackageAgentTest, PackedCheckpointPlaysAsTheRunnerAndKaggleStartIt) {
  ScopedTestFolder folder;
  const std::string ckpt = TrainTinyCheckpoint(folder.path() + "/run");
  const std::string archive = folder.path() + "/submission.tar.gz";
  const std::string script = LUXRL_REPO_DIR "/deploy/package_agent.sh";
  const std::vector<std::string> env = {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR};
  ProcessResult r = RunProcess(
      {"env", env[0], "bash", script, ckpt, archive, "--deterministic"});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("libraries")) << r;
  const std::string unpacked = folder.path() + "/submission";
  std::filesystem::create_directories(unpacked);
  r = RunProcess({"tar", "-xzf", archive, "-C", unpacked});
  ASSERT_EQ(r.exit_code, 0) << r;
  for (const char* file :
       {"main.py", "agent.out", "lux_agent", "model.pt", "config.textproto"}) {
    EXPECT_TRUE(std::filesystem::exists(unpacked + "/" + file)) << file;
  }
  // Every library but the C library's own resolves inside lib/.
  r = RunProcess({"env", "LD_LIBRARY_PATH=" + unpacked + "/lib", "ldd",
                  unpacked + "/lux_agent"});
  ASSERT_EQ(r.exit_code, 0) << r;
  int bundled = 0;
  for (absl::string_view line : absl::StrSplit(r.out, '\n')) {
    const size_t arrow = line.find("=> /");
    if (arrow == absl::string_view::npos) continue;
    const std::string path(line.substr(arrow + 3));
    if (absl::StrContains(path, "/libc.so") ||
        absl::StrContains(path, "/libm.so") ||
        absl::StrContains(path, "/libpthread.so") ||
        absl::StrContains(path, "/libdl.so") ||
        absl::StrContains(path, "/librt.so") ||
        absl::StrContains(path, "/libresolv.so")) {
      continue;
    }
    EXPECT_TRUE(absl::StartsWith(path, unpacked + "/lib/")) << line;
    ++bundled;
  }
  EXPECT_GT(bundled, 10);

  const auto replay_of = [](const std::string& spec, const std::string& dir) {
    return ReplayOfSeed9(spec, "ice_miner", dir);
  };
  const nlohmann::json in_process = replay_of(ckpt, folder.path() + "/r0");
  ASSERT_TRUE(in_process.contains("actions"));
  const std::string kaggle_driver =
      "import json, sys, types; sys.path.insert(0, '.'); import main\n"
      "for line in sys.stdin:\n"
      "  d = json.loads(line)\n"
      "  o = types.SimpleNamespace(obs=json.dumps(d['obs']), step=d['step'], "
      "remainingOverageTime=d['remainingOverageTime'], player=d['player'], "
      "reward=d['reward'])\n"
      "  c = {'env_cfg': d['info'].get('env_cfg')}\n"
      "  print(json.dumps(main.agent_fn(o, c)), flush=True)\n";
  std::ofstream(folder.path() + "/kaggle_driver.py") << kaggle_driver;
  int run = 1;
  for (const std::string& command :
       {"cd " + unpacked + " && exec python3 main.py",
        "cd " + unpacked + " && exec python3 " + folder.path() +
            "/kaggle_driver.py"}) {
    SCOPED_TRACE(command);
    const std::string dir = folder.path() + "/r" + std::to_string(run++);
    const nlohmann::json packed = replay_of("cmd:" + command, dir);
    ASSERT_TRUE(packed.contains("actions"));
    EXPECT_EQ(packed["actions"], in_process["actions"]);
    EXPECT_EQ(packed["observations"], in_process["observations"]);
  }

  // An agent that does not start, or an archive of another kind, is refused.
  r = RunProcess(
      {"env", env[0], "bash", script, "genius", folder.path() + "/x.tar.gz"});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr("does not start")) << r;
  r = RunProcess({"env", env[0], "bash", script, ckpt, "x.zip"});
  EXPECT_EQ(r.exit_code, 2) << r;
}

// An ensemble packs every member (model.pt, model-1.pt) and plays as
// lux_match's ensemble: does in process; the config of a BC run's epoch
// checkpoints (<run>/epochs/epoch-NN/ckpt-N) is found three folders up. An
// ensemble without members or with a member of another model is refused.
TEST(PackageAgentTest, PacksAnEnsembleOfEpochCheckpoints) {
  ScopedTestFolder folder;
  const std::string a = TrainTinyCheckpoint(folder.path() + "/run");
  const std::string b = TrainTinyCheckpoint(folder.path() + "/run2", "2");
  const std::string bc = folder.path() + "/bc";
  const std::string epoch1 = bc + "/epochs/epoch-01/ckpt-00000000";
  const std::string epoch2 = bc + "/epochs/epoch-02/ckpt-00000000";
  std::filesystem::create_directories(epoch1);
  std::filesystem::create_directories(epoch2);
  std::filesystem::copy(folder.path() + "/run/config.textproto",
                        bc + "/config.textproto");
  std::filesystem::copy(a, epoch1);
  std::filesystem::copy(b, epoch2);

  const std::string archive = folder.path() + "/ensemble.tar.gz";
  const std::string script = LUXRL_REPO_DIR "/deploy/package_agent.sh";
  const std::string env = "LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR;
  ProcessResult r = RunProcess({"env", env, "bash", script,
                                "ensemble:" + epoch1 + "," + epoch2, archive,
                                "--deterministic", "--no-libs"});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("--model ensemble:model.pt,model-1.pt")) << r;
  const std::string unpacked = folder.path() + "/submission";
  std::filesystem::create_directories(unpacked);
  r = RunProcess({"tar", "-xzf", archive, "-C", unpacked});
  ASSERT_EQ(r.exit_code, 0) << r;

  const auto replay_of = [](const std::string& spec, const std::string& dir) {
    return ReplayOfSeed9(spec, "random", dir);
  };
  const nlohmann::json in_process =
      replay_of("ensemble:" + a + "," + b, folder.path() + "/r0");
  const nlohmann::json packed = replay_of(
      "cmd:cd " + unpacked + " && exec python3 main.py", folder.path() + "/r1");
  ASSERT_TRUE(in_process.contains("actions") && packed.contains("actions"));
  EXPECT_EQ(packed["actions"], in_process["actions"]);
  // Not the game of either member alone.
  const nlohmann::json alone = replay_of(a, folder.path() + "/r2");
  ASSERT_TRUE(alone.contains("actions"));
  EXPECT_NE(alone["actions"], in_process["actions"]);

  r = RunProcess({"env", env, "bash", script,
                  "ensemble:", folder.path() + "/x.tar.gz", "--no-libs"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_THAT(r.err, HasSubstr("ensemble: needs checkpoints")) << r;
  const std::string other = folder.path() + "/other";
  std::filesystem::create_directories(other + "/checkpoints");
  std::filesystem::copy(b, other + "/checkpoints/ckpt-00000001");
  std::ifstream in(folder.path() + "/run/config.textproto");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(other + "/config.textproto")
      << absl::StrReplaceAll(text, {{"head_hidden: 8", "head_hidden: 16"}});
  r = RunProcess(
      {"env", env, "bash", script,
       "ensemble:" + epoch1 + "," + other + "/checkpoints/ckpt-00000001",
       folder.path() + "/y.tar.gz", "--no-libs"});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr("is another model")) << r;
  EXPECT_FALSE(std::filesystem::exists(folder.path() + "/y.tar.gz"));
}

}  // namespace
}  // namespace luxrl
