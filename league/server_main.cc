// league_server: serves a league folder over ZeroMQ (see league/server.h).
//
//   league_server --league_dir DIR [--config RUN.textproto] [--set F=V]...
//                 [--endpoint tcp://127.0.0.1:5557] [--pool_limit N ...]
//
// The settings are the run config's self_play and league sections
// (league/run_settings.h); each flag given overrides one of them. They are
// validated whether the league is new or not. A league keeps the settings
// it was created with (pool limit, eviction, payoff decay, TrueSkill env:
// its stored config): by default a server on an existing league uses them
// and warns, field by field, about the settings given that differ;
// --use_stored_config=false refuses to start instead.
//
// Prints "league_server: serving DIR on ENDPOINT" once bound (with port 0
// the real port; --endpoint_file also writes it to a file, for scripts).
// SIGINT/SIGTERM stop it cleanly; every acknowledged request is already
// durable, so kill -9 loses nothing acknowledged either.
#include <csignal>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "common/config/text_config.h"
#include "common/util/file_system.h"
#include "league/league.h"
#include "league/run_settings.h"
#include "league/server.h"
#include "proto/config.pb.h"

ABSL_FLAG(std::string, league_dir, "", "league folder (created if missing)");
ABSL_FLAG(std::optional<std::string>, endpoint, std::nullopt,
          "ZeroMQ endpoint to bind, port 0 = any free port (default "
          "league.endpoint, tcp://127.0.0.1:5557)");
ABSL_FLAG(bool, allow_public_bind, false,
          "allow binding a non-loopback interface (e.g. tcp://*:5557)");
ABSL_FLAG(std::optional<std::string>, curve_keys_dir, std::nullopt,
          "the run's CURVE keys (deploy/keys.sh RUN_DIR makes RUN_DIR/keys); "
          "needed to bind off loopback (default cluster.curve_keys_dir)");
ABSL_FLAG(std::string, endpoint_file, "",
          "if set, write the bound endpoint to this file");
ABSL_FLAG(bool, use_stored_config, true,
          "an existing league keeps the config it was created with (pool "
          "limit, eviction, payoff decay, TrueSkill env): true = use it and "
          "warn about each setting given that differs; false = refuse to "
          "start unless the settings match it");
// The league settings come from the run config (--config FILE.textproto and
// --set FIELD=VALUE, as every process of a run reads it; defaults =
// proto/config.proto = the league library's). These flags override single
// fields of it when given.
ABSL_FLAG(std::string, config, "",
          "run config in protobuf text format (deploy/configs/); its "
          "self_play and league sections give the settings below");
ABSL_FLAG(
    std::optional<int64_t>, pool_limit, std::nullopt,
    "most non-anchor entries (0 = no limit; default self_play.pool_size)");
ABSL_FLAG(std::optional<std::string>, eviction, std::nullopt,
          "fifo or lowest_rating (default self_play.eviction)");
ABSL_FLAG(std::optional<double>, payoff_decay, std::nullopt,
          "payoff decay per update, in (0, 1] (default league.payoff_decay)");
ABSL_FLAG(std::optional<double>, ts_mu, std::nullopt,
          "TrueSkill mu of a new rating (default league.trueskill_mu)");
ABSL_FLAG(std::optional<double>, ts_sigma, std::nullopt,
          "TrueSkill sigma of a new rating (default league.trueskill_sigma)");
ABSL_FLAG(std::optional<double>, ts_beta, std::nullopt,
          "TrueSkill beta (default league.trueskill_beta)");
ABSL_FLAG(std::optional<double>, ts_tau, std::nullopt,
          "TrueSkill tau (default league.trueskill_tau)");
ABSL_FLAG(std::optional<double>, ts_draw_probability, std::nullopt,
          "TrueSkill draw probability (default "
          "league.trueskill_draw_probability)");
ABSL_FLAG(std::optional<std::string>, default_mixture, std::nullopt,
          "sampler mixture when a request names none (default "
          "self_play.mixture), e.g. "
          "\"0.35:uniform:latest,0.5:pfsp_hard,0.15:pfsp_hard:oldest_"
          "fraction=0.5\"");
ABSL_FLAG(std::optional<uint64_t>, seed, std::nullopt,
          "seed of the opponent sampler (default league.seed)");
ABSL_FLAG(int64_t, max_request_mb, 256, "largest request accepted, MiB");
ABSL_FLAG(int64_t, max_chunk_mb, 16, "largest GetCheckpoint chunk, MiB");

namespace {

luxrl::league::LeagueServer* g_server = nullptr;

void HandleSignal(int) {
  if (g_server != nullptr) g_server->Stop();
}

// Tells that the league's `stored` config is used instead of the `given`
// settings: one line per field that differs, named as in league_ctl stats.
void WarnAboutIgnoredSettings(const std::string& folder,
                              const luxrl::league::LeagueConfig& stored,
                              const luxrl::league::LeagueConfig& given) {
  std::fprintf(stderr,
               "league_server: warning: the league in %s keeps the config it "
               "was created with; ignoring the settings given that differ "
               "(--use_stored_config=false refuses to start instead):\n",
               folder.c_str());
  for (const luxrl::league::ConfigFieldDifference& d :
       luxrl::league::ConfigDifferences(given, stored)) {
    std::fprintf(stderr, "league_server:   %.*s: given %s, stored %s (used)\n",
                 static_cast<int>(d.field.size()), d.field.data(), d.a.c_str(),
                 d.b.c_str());
  }
}

int Fail(const std::string& what, const absl::Status& status) {
  std::fprintf(stderr, "league_server: %s: %s\n", what.c_str(),
               status.ToString().c_str());
  return 1;
}

// A bad flag or config: exit 2 like other usage errors.
int Usage(const std::string& what, const absl::Status& status) {
  std::fprintf(stderr, "league_server: %s: %s\n", what.c_str(),
               std::string(status.message()).c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(
      "Serves a league (checkpoint pool, TrueSkill ratings, PFSP opponents) "
      "over ZeroMQ.\nUsage: league_server --league_dir DIR [flags]");
  // --set may repeat and its values may hold commas (mixtures), which
  // absl's list flags would split: take them out before absl parses.
  std::vector<std::string> overrides;
  std::vector<char*> rest = {argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--set" || arg == "-set") {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "league_server: --set needs FIELD=VALUE\n");
        return 2;
      }
      overrides.push_back(argv[++i]);
    } else if (arg.rfind("--set=", 0) == 0) {
      overrides.push_back(arg.substr(6));
    } else {
      rest.push_back(argv[i]);
    }
  }
  absl::ParseCommandLine(static_cast<int>(rest.size()), rest.data());
  using namespace luxrl::league;
  const std::string folder = absl::GetFlag(FLAGS_league_dir);
  if (folder.empty()) {
    std::fprintf(stderr, "league_server: --league_dir is required\n");
    return 2;
  }
  luxrl::proto::RunConfig run_config;
  if (const std::string path = absl::GetFlag(FLAGS_config); !path.empty()) {
    if (absl::Status s = luxrl::config::ReadTextConfig(path, run_config);
        !s.ok()) {
      return Usage("--config", s);
    }
  }
  if (absl::Status s = luxrl::config::ApplyOverrides(overrides, run_config);
      !s.ok()) {
    return Usage("--set", s);
  }
  if (auto v = absl::GetFlag(FLAGS_pool_limit)) {
    // 0 (no limit) is a server-only value; the run config's pool_size >= 1.
    if (*v < 0) {
      return Usage("--pool_limit",
                   absl::InvalidArgumentError(
                       absl::StrCat("must be >= 0 (0 = no limit), got ", *v)));
    }
  }
  if (auto v = absl::GetFlag(FLAGS_eviction)) {
    run_config.mutable_self_play()->set_eviction(*v);
  }
  if (auto v = absl::GetFlag(FLAGS_default_mixture)) {
    run_config.mutable_self_play()->set_mixture(*v);
  }
  luxrl::proto::LeagueServiceConfig& service = *run_config.mutable_league();
  if (auto v = absl::GetFlag(FLAGS_payoff_decay)) service.set_payoff_decay(*v);
  if (auto v = absl::GetFlag(FLAGS_ts_mu)) service.set_trueskill_mu(*v);
  if (auto v = absl::GetFlag(FLAGS_ts_sigma)) service.set_trueskill_sigma(*v);
  if (auto v = absl::GetFlag(FLAGS_ts_beta)) service.set_trueskill_beta(*v);
  if (auto v = absl::GetFlag(FLAGS_ts_tau)) service.set_trueskill_tau(*v);
  if (auto v = absl::GetFlag(FLAGS_ts_draw_probability)) {
    service.set_trueskill_draw_probability(*v);
  }
  if (auto v = absl::GetFlag(FLAGS_endpoint)) service.set_endpoint(*v);
  if (auto v = absl::GetFlag(FLAGS_seed)) service.set_seed(*v);
  absl::StatusOr<LeagueRunSettings> settings = LeagueSettingsOf(run_config);
  if (!settings.ok()) return Usage("settings", settings.status());
  if (auto v = absl::GetFlag(FLAGS_pool_limit)) {
    settings->league.pool_limit = *v;
  }

  // Whether the stored part of the settings was given at all (a run config,
  // an override or a flag): only then can a stored config ignore it.
  const bool league_settings_given =
      !absl::GetFlag(FLAGS_config).empty() || !overrides.empty() ||
      absl::GetFlag(FLAGS_pool_limit) || absl::GetFlag(FLAGS_eviction) ||
      absl::GetFlag(FLAGS_payoff_decay) || absl::GetFlag(FLAGS_ts_mu) ||
      absl::GetFlag(FLAGS_ts_sigma) || absl::GetFlag(FLAGS_ts_beta) ||
      absl::GetFlag(FLAGS_ts_tau) || absl::GetFlag(FLAGS_ts_draw_probability);

  OpenOptions open;
  open.use_stored_config = absl::GetFlag(FLAGS_use_stored_config);
  open.config = settings->league;

  ServerOptions options;
  options.endpoint = settings->endpoint;
  options.allow_public_bind = absl::GetFlag(FLAGS_allow_public_bind);
  {
    const std::string keys_dir = absl::GetFlag(FLAGS_curve_keys_dir)
                                     .value_or(run_config.cluster().curve_keys_dir());
    absl::StatusOr<std::shared_ptr<const luxrl::net::CurveKeys>> curve =
        luxrl::net::LoadCurveKeysIfSet(keys_dir);
    if (!curve.ok()) return Usage("--curve_keys_dir", curve.status());
    options.curve = *std::move(curve);
  }
  options.service.seed = settings->seed;
  const int64_t max_request_mb = absl::GetFlag(FLAGS_max_request_mb);
  const int64_t max_chunk_mb = absl::GetFlag(FLAGS_max_chunk_mb);
  if (max_request_mb <= 0 || max_request_mb > 4096 || max_chunk_mb <= 0 ||
      max_chunk_mb > 4096) {
    std::fprintf(stderr,
                 "league_server: --max_request_mb and --max_chunk_mb must be "
                 "in 1..4096\n");
    return 2;
  }
  options.service.max_request_bytes = max_request_mb << 20;
  options.service.max_chunk_bytes = max_chunk_mb << 20;
  options.service.default_sampler.mixture = settings->default_sampler.mixture;
  if (absl::Status s = options.service.Validate(); !s.ok()) {
    return Fail("options", s);
  }

  absl::StatusOr<std::unique_ptr<League>> league = League::Open(folder, open);
  if (!league.ok())
    return Fail(absl::StrCat("opening ", folder), league.status());
  if (league_settings_given && (*league)->config() != settings->league) {
    WarnAboutIgnoredSettings(folder, (*league)->config(), settings->league);
  }
  zmq::context_t context;
  absl::StatusOr<std::unique_ptr<LeagueServer>> server =
      LeagueServer::Create(league->get(), options, context);
  if (!server.ok()) return Fail("starting the server", server.status());
  g_server = server->get();
  std::signal(SIGINT, HandleSignal);
  std::signal(SIGTERM, HandleSignal);

  const std::string endpoint_file = absl::GetFlag(FLAGS_endpoint_file);
  if (!endpoint_file.empty()) {
    if (absl::Status s = luxrl::util::PosixFileSystem()->WriteFileAtomic(
            endpoint_file, (*server)->endpoint() + "\n");
        !s.ok()) {
      return Fail("writing --endpoint_file", s);
    }
  }
  std::printf("league_server: serving %s on %s (%zu entries)\n", folder.c_str(),
              (*server)->endpoint().c_str(), (*league)->size());
  std::fflush(stdout);
  const absl::Status served = (*server)->Serve();
  g_server = nullptr;
  if (!served.ok()) return Fail("serving", served);
  std::printf("league_server: stopped\n");
  return 0;
}
