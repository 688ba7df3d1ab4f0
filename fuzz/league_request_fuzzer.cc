// Fuzz target: the league's request handling (league::LeagueService, the
// layer behind league_server's socket) on one durable league in a temporary
// folder that lives as long as the process. The input is one serialized
// LeagueRequest, or several separated by the 4 bytes "\n--\n" (handled as
// one batch, as the server does with what it read together). Every reply must
// parse as a LeagueReply: nothing a client sends may crash the service.
#include <stdlib.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "common/util/check.h"
#include "league/league.h"
#include "league/service.h"
#include "proto/league.pb.h"

namespace {

luxrl::league::LeagueService& Service() {
  static luxrl::league::LeagueService* const service = [] {
    static char folder[] = "/tmp/luxrl_league_fuzz_XXXXXX";
    LUXRL_CHECK(mkdtemp(folder) != nullptr);
    // The folder goes when the process ends normally (a crash keeps it).
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(folder, ignored);
    });
    luxrl::league::OpenOptions options;
    options.config.pool_limit = 16;  // evictions, and a bounded folder
    options.max_blob_bytes = 4096;
    options.journal_compact_bytes = 4096;
    options.log = [](const std::string&) {};
    absl::StatusOr<std::unique_ptr<luxrl::league::League>> league =
        luxrl::league::League::Open(std::string(folder) + "/league", options);
    LUXRL_CHECK(league.ok());
    luxrl::league::ServiceOptions service_options;
    service_options.max_request_bytes = 1 << 20;
    service_options.max_chunk_bytes = 1024;
    service_options.max_sample_count = 64;
    service_options.max_reports_per_request = 256;
    return new luxrl::league::LeagueService(league->release(),
                                            service_options);
  }();
  return *service;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> requests;
  size_t start = 0;
  while (true) {
    const size_t cut = input.find("\n--\n", start);
    requests.push_back(input.substr(start, cut == std::string_view::npos
                                               ? std::string_view::npos
                                               : cut - start));
    if (cut == std::string_view::npos) break;
    start = cut + 4;
  }
  static const bool verbose = std::getenv("LUXRL_FUZZ_VERBOSE") != nullptr;
  for (const std::string& reply : Service().HandleBatch(requests)) {
    luxrl::proto::LeagueReply parsed;
    LUXRL_CHECK(parsed.ParseFromString(reply));
    if (verbose) {
      std::fprintf(stderr, "league: body %d error %d\n",
                   static_cast<int>(parsed.body_case()), parsed.error().code());
    }
  }
  return 0;
}
