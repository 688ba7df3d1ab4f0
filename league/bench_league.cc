// bench_league: SampleOpponent and ReportResult throughput and latency of a
// league_server over TCP loopback, with 1 and 8 concurrent clients (one
// thread and connection each) against a pool of 100 entries.
//
//   bench_league [--pool 100] [--clients 1,8] [--requests 2000]
//                [--mixture 0.5:pfsp_hard,0.5:paper] [--league_dir DIR]
//                [--progress auto|bar|lines|off] [--no_progress]
//
// The server runs in this process on its own thread (the same code as
// league_server) with a fresh league in a temp folder (or --league_dir,
// which must not exist yet), so reports pay the real durable write (fsync).
// Progress (rows measured) goes to stderr between measurements, never while
// requests are timed (common/util/progress.h).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/progress.h"
#include "league/client.h"
#include "league/league.h"
#include "league/server.h"

ABSL_FLAG(int, pool, 100, "entries in the pool");
ABSL_FLAG(std::string, clients, "1,8", "client counts to measure");
ABSL_FLAG(int, requests, 2000, "requests per client and operation");
ABSL_FLAG(std::string, mixture, "0.5:pfsp_hard,0.5:paper",
          "sampler mixture of the SampleOpponent requests");
ABSL_FLAG(int, warmup_games, 5000,
          "reports played before measuring, so the payoff table is full");
ABSL_FLAG(std::string, league_dir, "", "league folder (default: a temp dir)");
ABSL_FLAG(std::string, progress, "auto",
          "progress on stderr: auto (a bar on a terminal, else a line every "
          "10 s), bar, lines or off");
ABSL_FLAG(bool, no_progress, false, "no progress (--progress=off)");

namespace {

using Clock = std::chrono::steady_clock;
using luxrl::league::LeagueClient;

[[noreturn]] void Die(const std::string& what, const absl::Status& status) {
  std::fprintf(stderr, "bench_league: %s: %s\n", what.c_str(),
               status.ToString().c_str());
  std::exit(1);
}

struct Result {
  double seconds = 0;
  std::vector<double> latencies_us;
};

enum class Op { kSample, kReport };

Result Measure(zmq::context_t& context, const std::string& endpoint,
               const std::vector<int64_t>& ids, Op op, int clients,
               int requests, const std::string& mixture) {
  std::vector<std::vector<double>> latencies(clients);
  std::vector<std::thread> threads;
  std::vector<std::unique_ptr<LeagueClient>> connections;
  for (int c = 0; c < clients; ++c) {
    luxrl::league::ClientOptions options;
    options.endpoint = endpoint;
    options.timeout_ms = 10000;
    absl::StatusOr<std::unique_ptr<LeagueClient>> client =
        LeagueClient::Connect(context, options);
    if (!client.ok()) Die("connect", client.status());
    connections.push_back(*std::move(client));
  }
  const Clock::time_point start = Clock::now();
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      std::mt19937_64 rng(1000 + c);
      LeagueClient& client = *connections[c];
      latencies[c].reserve(requests);
      for (int r = 0; r < requests; ++r) {
        const int64_t a = ids[rng() % ids.size()];
        int64_t b = ids[rng() % ids.size()];
        while (b == a) b = ids[rng() % ids.size()];
        const Clock::time_point t0 = Clock::now();
        if (op == Op::kSample) {
          luxrl::proto::SampleOpponentRequest request;
          request.set_requester_id(a);
          request.set_mixture(mixture);
          request.set_count(1);
          absl::StatusOr<std::vector<luxrl::proto::SampledEntryMsg>> sampled =
              client.Sample(request);
          if (!sampled.ok()) Die("sample", sampled.status());
        } else {
          const auto outcome = static_cast<luxrl::league::Outcome>(rng() % 3);
          absl::StatusOr<std::vector<absl::Status>> statuses =
              client.Report({{a, b, outcome}});
          if (!statuses.ok()) Die("report", statuses.status());
          if (!statuses->front().ok()) Die("report", statuses->front());
        }
        latencies[c].push_back(
            std::chrono::duration<double, std::micro>(Clock::now() - t0)
                .count());
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  Result result;
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (const auto& l : latencies) {
    result.latencies_us.insert(result.latencies_us.end(), l.begin(), l.end());
  }
  std::sort(result.latencies_us.begin(), result.latencies_us.end());
  return result;
}

double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  const size_t index = std::min(
      sorted.size() - 1, static_cast<size_t>(p * (sorted.size() - 1) + 0.5));
  return sorted[index];
}

}  // namespace

int main(int argc, char** argv) {
  absl::ParseCommandLine(argc, argv);
  using namespace luxrl::league;
  luxrl::util::ProgressMode progress_mode = luxrl::util::ProgressMode::kOff;
  if (!absl::GetFlag(FLAGS_no_progress) &&
      !luxrl::util::ParseProgressMode(absl::GetFlag(FLAGS_progress),
                                      &progress_mode)) {
    std::fprintf(stderr,
                 "bench_league: --progress is auto, bar, lines or off, not "
                 "\"%s\"\n",
                 absl::GetFlag(FLAGS_progress).c_str());
    return 2;
  }
  std::vector<int> client_counts;
  for (absl::string_view part :
       absl::StrSplit(absl::GetFlag(FLAGS_clients), ',')) {
    int n = 0;
    if (!absl::SimpleAtoi(part, &n) || n <= 0 || n > 256) {
      std::fprintf(stderr, "bench_league: bad --clients entry \"%s\"\n",
                   std::string(part).c_str());
      return 2;
    }
    client_counts.push_back(n);
  }
  const int pool_size = absl::GetFlag(FLAGS_pool);
  const int requests = absl::GetFlag(FLAGS_requests);
  if (pool_size < 2 || requests <= 0) {
    std::fprintf(stderr, "bench_league: need --pool >= 2 and --requests > 0\n");
    return 2;
  }
  std::string folder = absl::GetFlag(FLAGS_league_dir);
  if (folder.empty()) {
    char pattern[] = "/tmp/bench_league.XXXXXX";
    if (mkdtemp(pattern) == nullptr) {
      std::perror("bench_league: mkdtemp");
      return 1;
    }
    folder = std::string(pattern) + "/league";
  }

  OpenOptions open;
  absl::StatusOr<std::unique_ptr<League>> league = League::Open(folder, open);
  if (!league.ok()) Die("open", league.status());
  std::vector<int64_t> ids;
  for (int i = 0; i < pool_size; ++i) {
    CheckpointInfo info{"main", i, int64_t{1000} * i, "bench"};
    absl::StatusOr<int64_t> id =
        (*league)->Register(info, std::string(1024, static_cast<char>(i)));
    if (!id.ok()) Die("register", id.status());
    ids.push_back(*id);
  }
  {
    std::mt19937_64 rng(7);
    std::vector<Report> warmup;
    for (int g = 0; g < absl::GetFlag(FLAGS_warmup_games); ++g) {
      const int64_t a = ids[rng() % ids.size()];
      int64_t b = ids[rng() % ids.size()];
      while (b == a) b = ids[rng() % ids.size()];
      warmup.push_back({a, b, static_cast<Outcome>(rng() % 3)});
    }
    absl::StatusOr<std::vector<absl::Status>> applied =
        (*league)->ReportResults(warmup);
    if (!applied.ok()) Die("warmup", applied.status());
  }

  zmq::context_t context;
  ServerOptions options;
  options.endpoint = "tcp://127.0.0.1:0";
  absl::StatusOr<std::unique_ptr<LeagueServer>> server =
      LeagueServer::Create(league->get(), options, context);
  if (!server.ok()) Die("server", server.status());
  std::thread serving([&] {
    absl::Status s = (*server)->Serve();
    if (!s.ok()) Die("serve", s);
  });

  std::printf(
      "bench_league: pool %d entries, %zu payoff pairs, %d requests "
      "per client, server %s, folder %s\n",
      pool_size, (*league)->payoff().num_pairs(), requests,
      (*server)->endpoint().c_str(), folder.c_str());
  std::printf("%-14s %7s %12s %9s %9s %9s\n", "operation", "clients",
              "requests/s", "p50 us", "p99 us", "max us");
  std::fflush(stdout);  // the header before the bar
  luxrl::util::Progress progress("bench_league",
                                 2 * static_cast<int64_t>(client_counts.size()),
                                 "rows", progress_mode);
  for (int clients : client_counts) {
    for (Op op : {Op::kSample, Op::kReport}) {
      progress.SetItem(
          absl::StrCat(op == Op::kSample ? "SampleOpponent" : "ReportResult",
                       ", ", clients, clients == 1 ? " client" : " clients"));
      const Result result =
          Measure(context, (*server)->endpoint(), ids, op, clients, requests,
                  absl::GetFlag(FLAGS_mixture));
      progress.Add(1);
      progress.Clear();  // the row on a line of its own on a terminal
      std::printf("%-14s %7d %12.0f %9.0f %9.0f %9.0f\n",
                  op == Op::kSample ? "SampleOpponent" : "ReportResult",
                  clients, result.latencies_us.size() / result.seconds,
                  Percentile(result.latencies_us, 0.5),
                  Percentile(result.latencies_us, 0.99),
                  result.latencies_us.back());
      std::fflush(stdout);
    }
  }
  progress.Finish();
  (*server)->Stop();
  serving.join();
  const auto& counters = (*server)->service().counters();
  auto counter = [&](const char* name) {
    auto it = counters.find(name);
    return it == counters.end() ? int64_t{0} : it->second;
  };
  std::printf(
      "server: %lld report requests in %lld commits (%.1f per "
      "durable write)\n",
      static_cast<long long>(counter("requests.report_result")),
      static_cast<long long>(counter("commits")),
      counter("commits") == 0
          ? 0.0
          : static_cast<double>(counter("requests.report_result")) /
                counter("commits"));
  return 0;
}
