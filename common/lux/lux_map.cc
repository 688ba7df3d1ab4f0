// lux_map: the official engine's map for a seed, and a checker against a
// recorded corpus.
//
//   lux_map SEED
//       prints the map: type, distribution, symmetry, factories per team,
//       counts, and an ASCII picture of rubble, ice and ore
//   lux_map SEED --png OUT.png [--scale K]
//       also writes a picture (K pixels per cell, default 8)
//   lux_map --check FILE [--progress auto|bar|lines|off]
//       generates every seed of a map corpus (gzip JSON lines, see
//       shared/conformance/lux/README.md section 8), prints how many match
//       exactly and the first mismatching seeds with the number of differing
//       cells per field; exits 1 on any mismatch, 2 when the file cannot be
//       read whole (missing, damaged, truncated) or a record is malformed
//       (the message names the file, line and field); progress goes to
//       stderr (common/util/progress.h)
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lux/config.h"
#include "common/lux/map_corpus.h"
#include "common/lux/mapgen.h"
#include "common/lux/render.h"
#include "common/util/progress.h"

namespace luxrl::lux {
namespace {

int Usage() {
  std::fprintf(stderr,
               "usage: lux_map SEED [--png OUT.png] [--scale K]\n"
               "       lux_map --check MAPS.jsonl.gz [--progress MODE]\n"
               "  %s\n",
               util::kProgressFlagHelp);
  return 2;
}

bool ParseInt(const std::string& s, int64_t& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno != 0 || *end != '\0') return false;
  out = v;
  return true;
}

char CellChar(const Board& b, int x, int y) {
  const int i = b.Index(x, y);
  if (b.ice[i]) return 'I';
  if (b.ore[i]) return 'O';
  const int r = b.rubble[i];
  if (r == 0) return '.';
  if (r >= 100) return '#';
  return static_cast<char>('0' + r / 10);
}

void PrintMap(const GeneratedMap& m) {
  const Board& b = m.board;
  int ice = 0, ore = 0, spawns = 0;
  int64_t rubble = 0;
  for (int i = 0; i < b.NumCells(); ++i) {
    ice += b.ice[i];
    ore += b.ore[i];
    spawns += b.valid_spawns_mask[i];
    rubble += b.rubble[i];
  }
  std::printf(
      "seed %lld (board seed %u): %s, %s, symmetry %s, %d factories per team\n",
      static_cast<long long>(m.seed), m.board_seed,
      std::string(MapTypeName(m.map_type)).c_str(),
      std::string(MapDistributionName(m.distribution)).c_str(),
      std::string(SymmetryName(m.symmetry)).c_str(), b.factories_per_team);
  std::printf("%dx%d, ice %d, ore %d, rubble sum %lld, valid spawns %d\n",
              b.size, b.size, ice, ore, static_cast<long long>(rubble), spawns);
  std::printf(
      "legend: I ice, O ore, . no rubble, 0-9 rubble/10, # rubble 100; x to "
      "the right, "
      "y down\n");
  for (int y = 0; y < b.size; ++y) {
    std::string line;
    for (int x = 0; x < b.size; ++x) line.push_back(CellChar(b, x, y));
    std::printf("%s\n", line.c_str());
  }
}

int Check(const std::string& path, util::ProgressMode mode) {
  absl::StatusOr<std::vector<MapRecord>> records = ReadMapCorpus(path);
  if (!records.ok()) {
    std::fprintf(stderr, "lux_map: %s\n",
                 std::string(records.status().message()).c_str());
    return 2;
  }
  int exact = 0, shown = 0;
  const EnvConfig config;
  util::Progress progress("lux_map", static_cast<int64_t>(records->size()),
                          "maps", mode);
  for (const MapRecord& record : *records) {
    absl::StatusOr<GeneratedMap> m = GenerateMap(config, record.seed);
    std::string diff;
    if (!m.ok()) {
      diff = std::string(m.status().message());
    } else if (std::string d = MapDifference(record, *m); !d.empty()) {
      diff = absl::StrCat(std::string(MapTypeName(m->map_type)), " ", d);
    }
    if (diff.empty()) {
      ++exact;
    } else if (shown++ < 20) {
      progress.Clear();
      std::printf("MISMATCH seed %lld: %s\n",
                  static_cast<long long>(record.seed), diff.c_str());
      std::fflush(stdout);
    }
    progress.Add(1);
  }
  progress.Finish();
  const int total = static_cast<int>(records->size());
  std::printf("%d of %d seeds match exactly\n", exact, total);
  return exact == total && total > 0 ? 0 : 1;
}

}  // namespace
}  // namespace luxrl::lux

int main(int argc, char** argv) {
  using namespace luxrl::lux;
  if (argc < 2) return Usage();
  const std::string first = argv[1];
  if (first == "--help" || first == "-h") {
    Usage();
    return 0;
  }
  if (first == "--check") {
    std::string path, error;
    luxrl::util::ProgressMode mode = luxrl::util::ProgressMode::kAuto;
    for (int i = 2; i < argc; ++i) {
      if (luxrl::util::ConsumeProgressFlag(argc, argv, i, &mode, &error)) {
        if (!error.empty()) {
          std::fprintf(stderr, "lux_map: %s\n", error.c_str());
          return Usage();
        }
      } else if (path.empty()) {
        path = argv[i];
      } else {
        return Usage();
      }
    }
    if (path.empty()) return Usage();
    return Check(path, mode);
  }
  int64_t seed = 0;
  if (!ParseInt(first, seed)) {
    std::fprintf(stderr, "lux_map: SEED must be an integer, got '%s'\n",
                 first.c_str());
    return 2;
  }
  std::string png;
  int64_t scale = 8;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--png" && i + 1 < argc) {
      png = argv[++i];
    } else if (a == "--scale" && i + 1 < argc && ParseInt(argv[i + 1], scale) &&
               scale >= 1 && scale <= kMaxRenderScale) {
      ++i;
    } else {
      return Usage();
    }
  }
  absl::StatusOr<GeneratedMap> m = GenerateMap(EnvConfig{}, seed);
  if (!m.ok()) {
    std::fprintf(stderr, "lux_map: %s\n",
                 std::string(m.status().message()).c_str());
    return 1;
  }
  PrintMap(*m);
  if (!png.empty()) {
    absl::Status st = WriteBoardPng(m->board, png, static_cast<int>(scale));
    if (!st.ok()) {
      std::fprintf(stderr, "lux_map: %s\n", std::string(st.message()).c_str());
      return 1;
    }
    std::printf("wrote %s\n", png.c_str());
  }
  return 0;
}
