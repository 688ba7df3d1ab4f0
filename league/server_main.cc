// league_server: serves a league folder over ZeroMQ (see league/server.h).
//
//   league_server --league_dir DIR [--endpoint tcp://127.0.0.1:5557]
//                 [--pool_limit N --eviction fifo|lowest_rating ...]
//
// Prints "league_server: serving DIR on ENDPOINT" once bound (with port 0
// the real port; --endpoint_file also writes it to a file, for scripts).
// SIGINT/SIGTERM stop it cleanly; every acknowledged request is already
// durable, so kill -9 loses nothing acknowledged either.
#include <csignal>
#include <cstdio>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "common/util/file_system.h"
#include "league/league.h"
#include "league/server.h"

ABSL_FLAG(std::string, league_dir, "", "league folder (created if missing)");
ABSL_FLAG(std::string, endpoint, "tcp://127.0.0.1:5557",
          "ZeroMQ endpoint to bind (port 0 = any free port)");
ABSL_FLAG(bool, allow_public_bind, false,
          "allow binding a non-loopback interface (e.g. tcp://*:5557)");
ABSL_FLAG(std::string, endpoint_file, "",
          "if set, write the bound endpoint to this file");
ABSL_FLAG(bool, use_stored_config, true,
          "for an existing league keep its stored config and ignore the "
          "config flags below; false: they must match it");
ABSL_FLAG(int64_t, pool_limit, 0, "most non-anchor entries (0 = no limit)");
ABSL_FLAG(std::string, eviction, "fifo", "fifo or lowest_rating");
ABSL_FLAG(double, payoff_decay, 0.99, "payoff decay per update, in (0, 1]");
ABSL_FLAG(double, ts_mu, 25.0, "TrueSkill mu of a new rating");
ABSL_FLAG(double, ts_sigma, 25.0 / 3.0, "TrueSkill sigma of a new rating");
ABSL_FLAG(double, ts_beta, 25.0 / 6.0, "TrueSkill beta");
ABSL_FLAG(double, ts_tau, 25.0 / 300.0, "TrueSkill tau");
ABSL_FLAG(double, ts_draw_probability, 0.1, "TrueSkill draw probability");
ABSL_FLAG(std::string, default_mixture, "1:paper",
          "sampler mixture when a request names none, e.g. "
          "\"0.35:uniform:latest,0.5:pfsp_hard,0.15:pfsp_hard:oldest_"
          "fraction=0.5\"");
ABSL_FLAG(uint64_t, seed, 0, "seed of the opponent sampler");
ABSL_FLAG(int64_t, max_request_mb, 256, "largest request accepted, MiB");
ABSL_FLAG(int64_t, max_chunk_mb, 16, "largest GetCheckpoint chunk, MiB");

namespace {

luxrl::league::LeagueServer* g_server = nullptr;

void HandleSignal(int) {
  if (g_server != nullptr) g_server->Stop();
}

int Fail(const std::string& what, const absl::Status& status) {
  std::fprintf(stderr, "league_server: %s: %s\n", what.c_str(),
               status.ToString().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(
      "Serves a league (checkpoint pool, TrueSkill ratings, PFSP opponents) "
      "over ZeroMQ.\nUsage: league_server --league_dir DIR [flags]");
  absl::ParseCommandLine(argc, argv);
  using namespace luxrl::league;
  const std::string folder = absl::GetFlag(FLAGS_league_dir);
  if (folder.empty()) {
    std::fprintf(stderr, "league_server: --league_dir is required\n");
    return 2;
  }
  OpenOptions open;
  open.use_stored_config = absl::GetFlag(FLAGS_use_stored_config);
  open.config.pool_limit = absl::GetFlag(FLAGS_pool_limit);
  absl::StatusOr<Eviction> eviction =
      ParseEviction(absl::GetFlag(FLAGS_eviction));
  if (!eviction.ok()) return Fail("--eviction", eviction.status());
  open.config.eviction = *eviction;
  open.config.payoff_decay = absl::GetFlag(FLAGS_payoff_decay);
  open.config.trueskill.mu = absl::GetFlag(FLAGS_ts_mu);
  open.config.trueskill.sigma = absl::GetFlag(FLAGS_ts_sigma);
  open.config.trueskill.beta = absl::GetFlag(FLAGS_ts_beta);
  open.config.trueskill.tau = absl::GetFlag(FLAGS_ts_tau);
  open.config.trueskill.draw_probability =
      absl::GetFlag(FLAGS_ts_draw_probability);

  ServerOptions options;
  options.endpoint = absl::GetFlag(FLAGS_endpoint);
  options.allow_public_bind = absl::GetFlag(FLAGS_allow_public_bind);
  options.service.seed = absl::GetFlag(FLAGS_seed);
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
  absl::StatusOr<std::vector<MixtureComponent>> mixture =
      ParseMixture(absl::GetFlag(FLAGS_default_mixture));
  if (!mixture.ok()) return Fail("--default_mixture", mixture.status());
  options.service.default_sampler.mixture = *mixture;
  if (absl::Status s = options.service.Validate(); !s.ok()) {
    return Fail("options", s);
  }

  absl::StatusOr<std::unique_ptr<League>> league = League::Open(folder, open);
  if (!league.ok())
    return Fail(absl::StrCat("opening ", folder), league.status());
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
