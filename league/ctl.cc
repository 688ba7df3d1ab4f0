#include "league/ctl.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "common/net/zmq_util.h"
#include "common/util/file_system.h"
#include "common/util/status_macros.h"
#include "league/client.h"
#include "league/payoff.h"
#include "league/records.h"
#include "league/sampling.h"
#include "league/trueskill.h"
#include "proto/league.pb.h"

namespace luxrl::league {
namespace {

constexpr char kEndpointEnv[] = "LUXRL_LEAGUE_ENDPOINT";

// ---------------------------------------------------------------------------
// Argument parsing. Every error here is a usage error (exit 2); the parse
// functions return InvalidArgument with the message to print.
// ---------------------------------------------------------------------------

// One option a command accepts. Flags (takes_value = false) only set
// `present`; valued options also store their value.
struct OptionSpec {
  std::string name;  // e.g. "--limit" or "-o"
  bool takes_value = true;
  std::string* value = nullptr;
  bool* present = nullptr;
};

struct GlobalArgs {
  std::string endpoint;
  bool endpoint_set = false;
  std::string timeout_ms;
  bool timeout_set = false;
  std::string curve_keys_dir;
  bool curve_set = false;
  bool help = false;
};

// The global options, accepted before and after the command.
std::vector<OptionSpec> GlobalSpecs(GlobalArgs& globals) {
  return {
      {"--endpoint", true, &globals.endpoint, &globals.endpoint_set},
      {"--timeout_ms", true, &globals.timeout_ms, &globals.timeout_set},
      {"--curve_keys_dir", true, &globals.curve_keys_dir, &globals.curve_set},
      {"--help", false, nullptr, &globals.help},
      {"-h", false, nullptr, &globals.help},
  };
}

bool LooksLikeOption(absl::string_view arg) {
  return arg.size() > 1 && arg[0] == '-';
}

// Parses args[*pos..] against `specs`. With `stop_at_positional`, stops at
// the first argument that is not an option (the command); otherwise
// collects non-options in `positionals` (a lone "--" makes every later
// argument positional). Options take their value as "--name=V" or from the
// next argument.
absl::Status ParseOptions(const std::vector<std::string>& args, size_t* pos,
                          const std::vector<OptionSpec>& specs,
                          bool stop_at_positional,
                          std::vector<std::string>* positionals) {
  bool only_positionals = false;
  std::map<std::string, bool> seen;
  while (*pos < args.size()) {
    const std::string& arg = args[*pos];
    if (only_positionals || !LooksLikeOption(arg)) {
      if (stop_at_positional) return absl::OkStatus();
      positionals->push_back(arg);
      ++*pos;
      continue;
    }
    if (arg == "--") {
      only_positionals = true;
      ++*pos;
      continue;
    }
    const size_t eq = arg.find('=');
    const std::string name = arg.substr(0, eq);
    const OptionSpec* spec = nullptr;
    for (const OptionSpec& s : specs) {
      if (s.name == name) spec = &s;
    }
    if (spec == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown option '", name, "'"));
    }
    if (seen[name]) {
      return absl::InvalidArgumentError(
          absl::StrCat("option ", name, " given more than once"));
    }
    seen[name] = true;
    ++*pos;
    if (spec->takes_value) {
      if (eq != std::string::npos) {
        *spec->value = arg.substr(eq + 1);
      } else if (*pos < args.size()) {
        *spec->value = args[(*pos)++];
      } else {
        return absl::InvalidArgumentError(
            absl::StrCat("option ", name, " needs a value"));
      }
    } else if (eq != std::string::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat("option ", name, " takes no value"));
    }
    if (spec->present != nullptr) *spec->present = true;
  }
  return absl::OkStatus();
}

// Numbers are parsed strictly: the whole text, no spaces, finite values.
absl::Status CheckNumberText(absl::string_view what, absl::string_view text) {
  if (text.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": empty number"));
  }
  for (char c : text) {
    if (absl::ascii_isspace(static_cast<unsigned char>(c))) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": not a number: '", text, "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> ParseInt64(absl::string_view what,
                                   absl::string_view text) {
  RETURN_IF_ERROR(CheckNumberText(what, text));
  int64_t value = 0;
  if (!absl::SimpleAtoi(text, &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": not an integer: '", text, "'"));
  }
  return value;
}

absl::StatusOr<int64_t> ParseNonNegative(absl::string_view what,
                                         absl::string_view text) {
  ASSIGN_OR_RETURN(const int64_t value, ParseInt64(what, text));
  if (value < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": must be >= 0, got ", value));
  }
  return value;
}

absl::StatusOr<int32_t> ParsePositiveInt32(absl::string_view what,
                                           absl::string_view text) {
  RETURN_IF_ERROR(CheckNumberText(what, text));
  int32_t value = 0;
  if (!absl::SimpleAtoi(text, &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": not an integer in range: '", text, "'"));
  }
  if (value <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": must be > 0, got ", value));
  }
  return value;
}

absl::StatusOr<double> ParseFiniteDouble(absl::string_view what,
                                         absl::string_view text) {
  RETURN_IF_ERROR(CheckNumberText(what, text));
  double value = 0;
  if (!absl::SimpleAtod(text, &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": not a number: '", text, "'"));
  }
  if (!std::isfinite(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": not a finite number: '", text, "'"));
  }
  return value;
}

// Exactly `count` comma-separated finite numbers.
absl::StatusOr<std::vector<double>> ParseDoubleList(absl::string_view what,
                                                    absl::string_view text,
                                                    size_t count,
                                                    absl::string_view format) {
  const std::vector<absl::string_view> parts = absl::StrSplit(text, ',');
  if (parts.size() != count) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": expected ", count, " comma-separated numbers (",
                     format, "), got '", text, "'"));
  }
  std::vector<double> values;
  for (absl::string_view part : parts) {
    ASSIGN_OR_RETURN(const double value, ParseFiniteDouble(what, part));
    values.push_back(value);
  }
  return values;
}

absl::StatusOr<Rating> ParseRatingArg(absl::string_view what,
                                      absl::string_view text) {
  ASSIGN_OR_RETURN(const std::vector<double> v,
                   ParseDoubleList(what, text, 2, "MU,SIGMA"));
  return Rating{v[0], v[1]};
}

absl::Status ExpectPositionals(absl::string_view command,
                               const std::vector<std::string>& positionals,
                               size_t count, absl::string_view what) {
  if (positionals.size() < count) {
    return absl::InvalidArgumentError(
        absl::StrCat(command, ": missing argument(s); expected ", what));
  }
  if (positionals.size() > count) {
    return absl::InvalidArgumentError(absl::StrCat(
        command, ": unexpected argument '", positionals[count], "'"));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------
// Output helpers.
// ---------------------------------------------------------------------------

// Fixed-point with `digits` decimals; a value that rounds to zero prints
// without a sign (a fresh rating's expose is -3.6e-15, not "-0.000").
std::string Fixed(double value, int digits = 3) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  std::string text = buffer;
  if (text[0] == '-' && text.find_first_not_of("-0.") == std::string::npos) {
    text.erase(0, 1);
  }
  return text;
}

std::string Exact(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

// A text table: columns padded to their widest cell, two spaces apart;
// `align` has one letter per column, 'l' or 'r'.
class Table {
 public:
  Table(std::vector<std::string> header, std::string align)
      : align_(std::move(align)) {
    rows_.push_back(std::move(header));
  }
  void AddRow(std::vector<std::string> row) { rows_.push_back(std::move(row)); }

  void Print(std::ostream& out) const {
    std::vector<size_t> widths(align_.size(), 0);
    for (const auto& row : rows_) {
      for (size_t i = 0; i < row.size() && i < widths.size(); ++i) {
        widths[i] = std::max(widths[i], row[i].size());
      }
    }
    for (const auto& row : rows_) {
      std::string line;
      for (size_t i = 0; i < row.size() && i < widths.size(); ++i) {
        if (i > 0) line += "  ";
        const std::string pad(widths[i] - row[i].size(), ' ');
        line += align_[i] == 'r' ? pad + row[i] : row[i] + pad;
      }
      while (!line.empty() && line.back() == ' ') line.pop_back();
      out << line << "\n";
    }
  }

 private:
  std::string align_;
  std::vector<std::vector<std::string>> rows_;
};

// Prints a failed request. Transport errors name the endpoint when the
// message does not already.
void PrintError(std::ostream& err, const absl::Status& status,
                const std::string& endpoint) {
  std::string message(status.message());
  if (message.empty()) message = status.ToString();
  const bool transport = status.code() == absl::StatusCode::kDeadlineExceeded ||
                         status.code() == absl::StatusCode::kUnavailable;
  if (transport && !endpoint.empty() &&
      message.find(endpoint) == std::string::npos) {
    absl::StrAppend(&message, " (endpoint ", endpoint, ")");
  }
  err << "error: " << message << "\n";
}

// ---------------------------------------------------------------------------
// Commands. Each has a parse step (usage errors) and a run step (request
// errors).
// ---------------------------------------------------------------------------

struct Context {
  std::string endpoint;
  int timeout_ms = kLeagueCtlDefaultTimeoutMs;
  zmq::context_t* zmq = nullptr;
  std::shared_ptr<const net::CurveKeys> curve;
  std::ostream* out = nullptr;
  std::ostream* err = nullptr;
};

absl::StatusOr<std::unique_ptr<LeagueClient>> Connect(const Context& ctx) {
  ClientOptions options;
  options.endpoint = ctx.endpoint;
  options.timeout_ms = ctx.timeout_ms;
  options.curve = ctx.curve;
  return LeagueClient::Connect(*ctx.zmq, options);
}

// --- pool ---

absl::Status RunPool(const Context& ctx) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  ASSIGN_OR_RETURN(const std::vector<proto::EntryMsg> entries,
                   client->ListPool());
  Table table({"id", "player", "version", "env_steps", "mu", "sigma", "expose",
               "games", "anchor", "blob_bytes"},
              "rlrrrrrrlr");
  int64_t anchors = 0;
  for (const proto::EntryMsg& e : entries) {
    if (e.anchor()) ++anchors;
    table.AddRow({absl::StrCat(e.id()), e.player_id(),
                  absl::StrCat(e.policy_version()), absl::StrCat(e.env_steps()),
                  Fixed(e.rating().mu()), Fixed(e.rating().sigma()),
                  Fixed(e.expose()), absl::StrCat(e.games()),
                  e.anchor() ? "yes" : "no", absl::StrCat(e.blob_size())});
  }
  std::ostream& out = *ctx.out;
  table.Print(out);
  out << entries.size() << (entries.size() == 1 ? " entry" : " entries") << " ("
      << anchors << (anchors == 1 ? " anchor" : " anchors") << ")\n";
  return absl::OkStatus();
}

// --- leaderboard ---

struct LeaderboardArgs {
  int32_t limit = 0;
};

absl::Status RunLeaderboard(const Context& ctx, const LeaderboardArgs& args) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  ASSIGN_OR_RETURN(const std::vector<proto::LeaderboardRow> rows,
                   client->Leaderboard(args.limit));
  std::ostream& out = *ctx.out;
  if (rows.empty()) {
    out << "leaderboard: empty pool\n";
    return absl::OkStatus();
  }
  const int64_t newest_id = rows[0].newest_id();
  out << "leaderboard: " << rows.size()
      << (rows.size() == 1 ? " entry" : " entries") << " by expose; ";
  if (newest_id >= 0) {
    out << "win rate vs the newest entry (id " << newest_id << ")\n";
  } else {
    out << "no non-anchor entry to compare with\n";
  }
  Table table({"rank", "id", "player", "version", "anchor", "mu", "sigma",
               "expose", "games", "win_vs_newest"},
              "rrlrlrrrrr");
  int rank = 0;
  for (const proto::LeaderboardRow& row : rows) {
    const proto::EntryMsg& e = row.entry();
    ++rank;
    table.AddRow({absl::StrCat(rank), absl::StrCat(e.id()), e.player_id(),
                  absl::StrCat(e.policy_version()), e.anchor() ? "yes" : "no",
                  Fixed(e.rating().mu()), Fixed(e.rating().sigma()),
                  Fixed(e.expose()), absl::StrCat(e.games()),
                  newest_id < 0 || e.id() == newest_id
                      ? std::string("-")
                      : Fixed(row.win_rate_vs_newest())});
  }
  table.Print(out);
  return absl::OkStatus();
}

// --- sample ---

absl::Status RunSample(const Context& ctx,
                       const proto::SampleOpponentRequest& request) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  ASSIGN_OR_RETURN(const std::vector<proto::SampledEntryMsg> sampled,
                   client->Sample(request));
  Table table({"draw", "id", "player", "version", "component"}, "rrlrr");
  std::map<int64_t, int64_t> counts;
  for (size_t i = 0; i < sampled.size(); ++i) {
    const proto::EntryMsg& e = sampled[i].entry();
    ++counts[e.id()];
    table.AddRow({absl::StrCat(i + 1), absl::StrCat(e.id()), e.player_id(),
                  absl::StrCat(e.policy_version()),
                  absl::StrCat(sampled[i].component())});
  }
  std::ostream& out = *ctx.out;
  table.Print(out);
  if (sampled.size() > 1) {
    std::vector<std::string> parts;
    for (const auto& [id, count] : counts) {
      parts.push_back(absl::StrCat(id, "=", count));
    }
    out << "count per id (" << sampled.size()
        << " draws): " << absl::StrJoin(parts, " ") << "\n";
  }
  return absl::OkStatus();
}

// --- report ---

absl::Status RunReport(const Context& ctx, const Report& report) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  ASSIGN_OR_RETURN(const std::vector<absl::Status> results,
                   client->Report({report}));
  if (results.size() != 1) {
    return absl::InternalError(absl::StrCat(
        "the server answered ", results.size(), " results for one report"));
  }
  RETURN_IF_ERROR(results[0]);
  std::ostream& out = *ctx.out;
  out << "accepted: " << report.a << " " << OutcomeName(report.outcome)
      << " vs " << report.b << "\n";
  // The new ratings, for information: the report itself succeeded even if
  // this fails.
  absl::StatusOr<std::vector<proto::EntryMsg>> entries = client->ListPool();
  if (!entries.ok()) {
    *ctx.err << "warning: could not fetch the new ratings: "
             << entries.status().message() << "\n";
    return absl::OkStatus();
  }
  Table table(
      {"id", "player", "version", "anchor", "mu", "sigma", "expose", "games"},
      "rlrlrrrr");
  for (int64_t id : {report.a, report.b}) {
    for (const proto::EntryMsg& e : *entries) {
      if (e.id() != id) continue;
      table.AddRow({absl::StrCat(e.id()), e.player_id(),
                    absl::StrCat(e.policy_version()), e.anchor() ? "yes" : "no",
                    Fixed(e.rating().mu()), Fixed(e.rating().sigma()),
                    Fixed(e.expose()), absl::StrCat(e.games())});
    }
  }
  table.Print(out);
  return absl::OkStatus();
}

// --- get ---

struct GetArgs {
  int64_t id = 0;
  std::string output;
  int64_t chunk_bytes = 0;
};

absl::Status RunGet(const Context& ctx, const GetArgs& args) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  proto::EntryMsg entry;
  ASSIGN_OR_RETURN(const std::string blob,
                   client->GetCheckpoint(args.id, &entry, args.chunk_bytes));
  // FILE.tmp, fsync, rename over FILE, fsync the folder.
  RETURN_IF_ERROR(util::PosixFileSystem()->WriteFileAtomic(args.output, blob));
  *ctx.out << "wrote " << blob.size() << " bytes to " << args.output << " (id "
           << entry.id() << ", sha256 " << entry.blob_sha256() << ")\n";
  return absl::OkStatus();
}

// --- stats ---

absl::Status RunStats(const Context& ctx) {
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  ASSIGN_OR_RETURN(const proto::StatsReply stats, client->Stats());
  std::ostream& out = *ctx.out;
  out << "pool_size " << stats.pool_size() << "\n";
  out << "anchors " << stats.anchors() << "\n";
  out << "next_id " << stats.next_id() << "\n";
  out << "uptime_seconds " << Fixed(stats.uptime_seconds()) << "\n";
  if (!stats.league_folder().empty()) {
    out << "league_folder " << stats.league_folder() << "\n";
  }
  if (!stats.config().empty()) {
    std::string config = stats.config();
    std::replace(config.begin(), config.end(), '\n', ' ');
    while (!config.empty() && config.back() == ' ') config.pop_back();
    out << "config " << config << "\n";
  }
  out << "counters " << stats.counters_size() << "\n";
  for (const proto::CounterMsg& counter : stats.counters()) {
    out << counter.name() << " " << counter.value() << "\n";
  }
  return absl::OkStatus();
}

// --- register ---

struct RegisterArgs {
  CheckpointInfo info;
  std::string blob_path;  // empty: an empty blob (anchors only)
  int64_t max_blob_bytes = kLeagueCtlDefaultMaxBlobBytes;
  std::optional<Rating> rating;
  bool anchor = false;
};

// The bytes of a regular file or a pipe (`--blob <(...)`, /dev/stdin), at
// most `max_bytes` of them: a bigger regular file is refused unread, a pipe
// is read to one byte past the limit and then refused. Devices (an endless
// /dev/zero), folders and sockets are refused before anything is read.
absl::StatusOr<std::string> ReadBlobFile(const std::string& path,
                                         int64_t max_bytes) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return absl::ErrnoToStatus(errno, absl::StrCat("open ", path));
  struct Closer {
    int fd;
    ~Closer() { close(fd); }
  } closer{fd};
  struct stat st;
  if (fstat(fd, &st) != 0) {
    return absl::ErrnoToStatus(errno, absl::StrCat("stat ", path));
  }
  const std::string limit =
      absl::StrCat("the limit is ", max_bytes, " (--max_blob_bytes)");
  if (S_ISREG(st.st_mode)) {
    if (st.st_size > max_bytes) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, " has ", st.st_size, " bytes; ", limit));
    }
  } else if (!S_ISFIFO(st.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, " is not a regular file or a pipe; --blob reads a checkpoint"));
  }
  std::string data;
  char buffer[1 << 16];
  while (static_cast<int64_t>(data.size()) <= max_bytes) {
    const int64_t wanted = std::min<int64_t>(
        sizeof(buffer), max_bytes + 1 - static_cast<int64_t>(data.size()));
    const ssize_t n = read(fd, buffer, static_cast<size_t>(wanted));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return absl::ErrnoToStatus(errno, absl::StrCat("read ", path));
    if (n == 0) return data;
    data.append(buffer, static_cast<size_t>(n));
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, " holds more than ", max_bytes, " bytes; ", limit));
}

absl::Status RunRegister(const Context& ctx, const RegisterArgs& args) {
  std::string blob;
  if (!args.blob_path.empty()) {
    ASSIGN_OR_RETURN(blob, ReadBlobFile(args.blob_path, args.max_blob_bytes));
  }
  ASSIGN_OR_RETURN(auto client, Connect(ctx));
  proto::EntryMsg entry;
  if (args.anchor) {
    ASSIGN_OR_RETURN(entry, client->AddAnchor(args.info, blob, *args.rating));
  } else {
    ASSIGN_OR_RETURN(entry, client->Register(args.info, blob, args.rating));
  }
  *ctx.out << entry.id() << "\n";
  return absl::OkStatus();
}

// --- rate ---

struct RateArgs {
  Rating winner;
  Rating loser;
  bool draw = false;
  TrueSkillEnv env;
};

absl::Status RunRate(const Context& ctx, const RateArgs& args) {
  ASSIGN_OR_RETURN(const auto rated,
                   Rate1vs1(args.env, args.winner, args.loser, args.draw));
  *ctx.out << "winner " << Exact(rated.first.mu) << " "
           << Exact(rated.first.sigma) << "\n"
           << "loser " << Exact(rated.second.mu) << " "
           << Exact(rated.second.sigma) << "\n";
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------
// Dispatch.
// ---------------------------------------------------------------------------

// What a command runs once its arguments parsed.
using Runner = std::function<absl::Status(const Context&)>;

// Parses the command's arguments (args[pos..]); returns the runner, or a
// usage error. `needs_server` is cleared for local commands.
absl::StatusOr<Runner> ParseCommand(const std::string& command,
                                    const std::vector<std::string>& args,
                                    size_t pos, GlobalArgs& globals,
                                    bool* needs_server) {
  *needs_server = true;
  std::vector<OptionSpec> specs = GlobalSpecs(globals);
  std::vector<std::string> positionals;
  auto parse = [&]() {
    return ParseOptions(args, &pos, specs, /*stop_at_positional=*/false,
                        &positionals);
  };

  if (command == "pool" || command == "stats") {
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 0, "nothing"));
    if (command == "pool") return Runner(RunPool);
    return Runner(RunStats);
  }

  if (command == "leaderboard") {
    std::string limit;
    bool has_limit = false;
    specs.push_back({"--limit", true, &limit, &has_limit});
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 0, "nothing"));
    LeaderboardArgs parsed;
    if (has_limit) {
      ASSIGN_OR_RETURN(parsed.limit, ParsePositiveInt32("--limit", limit));
    }
    return Runner(
        [parsed](const Context& ctx) { return RunLeaderboard(ctx, parsed); });
  }

  if (command == "sample") {
    std::string n, requester, rating, mixture;
    bool has_n = false, has_requester = false, has_rating = false,
         has_mixture = false, include_anchors = false, keep_requester = false;
    specs.push_back({"--n", true, &n, &has_n});
    specs.push_back({"--requester", true, &requester, &has_requester});
    specs.push_back({"--rating", true, &rating, &has_rating});
    specs.push_back({"--mixture", true, &mixture, &has_mixture});
    specs.push_back({"--include_anchors", false, nullptr, &include_anchors});
    specs.push_back({"--keep_requester", false, nullptr, &keep_requester});
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 0, "nothing"));
    proto::SampleOpponentRequest request;
    request.set_count(1);
    if (has_n) {
      ASSIGN_OR_RETURN(const int32_t count, ParsePositiveInt32("--n", n));
      request.set_count(count);
    }
    if (has_requester && has_rating) {
      return absl::InvalidArgumentError(
          "sample: give --requester ID or --rating MU,SIGMA, not both");
    }
    if (has_requester) {
      ASSIGN_OR_RETURN(const int64_t id,
                       ParseNonNegative("--requester", requester));
      request.set_requester_id(id);
    }
    if (has_rating) {
      ASSIGN_OR_RETURN(const Rating r, ParseRatingArg("--rating", rating));
      request.mutable_requester_rating()->set_mu(r.mu);
      request.mutable_requester_rating()->set_sigma(r.sigma);
    }
    if (has_mixture) {
      absl::StatusOr<std::vector<MixtureComponent>> components =
          ParseMixture(mixture);
      absl::Status valid = components.status();
      if (valid.ok()) {
        SamplerConfig config;
        config.mixture = *components;
        valid = ValidateSamplerConfig(config);
      }
      if (!valid.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat("--mixture: ", valid.message()));
      }
      request.set_mixture(mixture);
    }
    request.set_include_anchors(include_anchors);
    request.set_keep_requester(keep_requester);
    return Runner(
        [request](const Context& ctx) { return RunSample(ctx, request); });
  }

  if (command == "report") {
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(
        ExpectPositionals(command, positionals, 3, "A B win|draw|loss"));
    Report report;
    ASSIGN_OR_RETURN(report.a, ParseNonNegative("report: A", positionals[0]));
    ASSIGN_OR_RETURN(report.b, ParseNonNegative("report: B", positionals[1]));
    absl::StatusOr<Outcome> outcome = ParseOutcome(positionals[2]);
    if (!outcome.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("report: bad outcome '", positionals[2],
                       "' (expected win, draw or loss)"));
    }
    report.outcome = *outcome;
    return Runner(
        [report](const Context& ctx) { return RunReport(ctx, report); });
  }

  if (command == "get") {
    std::string output, chunk;
    bool has_output_short = false, has_output_long = false, has_chunk = false;
    std::string output_long;
    specs.push_back({"-o", true, &output, &has_output_short});
    specs.push_back({"--output", true, &output_long, &has_output_long});
    specs.push_back({"--chunk_bytes", true, &chunk, &has_chunk});
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 1, "ID -o FILE"));
    GetArgs parsed;
    ASSIGN_OR_RETURN(parsed.id, ParseNonNegative("get: ID", positionals[0]));
    if (has_output_short && has_output_long) {
      return absl::InvalidArgumentError("get: give -o or --output, not both");
    }
    if (!has_output_short && !has_output_long) {
      return absl::InvalidArgumentError("get: missing -o FILE");
    }
    parsed.output = has_output_short ? output : output_long;
    if (parsed.output.empty()) {
      return absl::InvalidArgumentError("get: empty output file name");
    }
    if (has_chunk) {
      ASSIGN_OR_RETURN(parsed.chunk_bytes,
                       ParseNonNegative("--chunk_bytes", chunk));
    }
    return Runner([parsed](const Context& ctx) { return RunGet(ctx, parsed); });
  }

  if (command == "register") {
    std::string player, version, env_steps, config_hash, blob, max_blob, mu,
        sigma;
    bool has_player = false, has_version = false, has_env_steps = false,
         has_config_hash = false, has_blob = false, has_max_blob = false,
         has_mu = false, has_sigma = false, anchor = false;
    specs.push_back({"--player", true, &player, &has_player});
    specs.push_back({"--version", true, &version, &has_version});
    specs.push_back({"--env_steps", true, &env_steps, &has_env_steps});
    specs.push_back({"--config_hash", true, &config_hash, &has_config_hash});
    specs.push_back({"--blob", true, &blob, &has_blob});
    specs.push_back({"--max_blob_bytes", true, &max_blob, &has_max_blob});
    specs.push_back({"--mu", true, &mu, &has_mu});
    specs.push_back({"--sigma", true, &sigma, &has_sigma});
    specs.push_back({"--anchor", false, nullptr, &anchor});
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 0, "nothing"));
    RegisterArgs parsed;
    if (!has_player) {
      return absl::InvalidArgumentError("register: missing --player P");
    }
    parsed.info.player_id = player;
    if (!has_version) {
      return absl::InvalidArgumentError("register: missing --version V");
    }
    ASSIGN_OR_RETURN(parsed.info.policy_version,
                     ParseNonNegative("--version", version));
    if (has_env_steps) {
      ASSIGN_OR_RETURN(parsed.info.env_steps,
                       ParseNonNegative("--env_steps", env_steps));
    }
    parsed.info.config_hash = config_hash;
    parsed.anchor = anchor;
    if (has_blob) {
      if (blob.empty()) {
        return absl::InvalidArgumentError("register: empty --blob file name");
      }
      parsed.blob_path = blob;
    } else if (!anchor) {
      return absl::InvalidArgumentError(
          "register: missing --blob FILE (only an --anchor may have none)");
    }
    if (has_max_blob) {
      ASSIGN_OR_RETURN(parsed.max_blob_bytes,
                       ParseNonNegative("--max_blob_bytes", max_blob));
    }
    if (has_mu != has_sigma) {
      return absl::InvalidArgumentError(
          "register: --mu and --sigma go together");
    }
    if (has_mu) {
      Rating rating;
      ASSIGN_OR_RETURN(rating.mu, ParseFiniteDouble("--mu", mu));
      ASSIGN_OR_RETURN(rating.sigma, ParseFiniteDouble("--sigma", sigma));
      parsed.rating = rating;
    } else if (anchor) {
      return absl::InvalidArgumentError(
          "register: --anchor needs its fixed rating: --mu M --sigma S");
    }
    return Runner(
        [parsed](const Context& ctx) { return RunRegister(ctx, parsed); });
  }

  if (command == "rate") {
    std::string winner, loser, env;
    bool has_winner = false, has_loser = false, has_env = false, draw = false;
    specs.push_back({"--winner", true, &winner, &has_winner});
    specs.push_back({"--loser", true, &loser, &has_loser});
    specs.push_back({"--draw", false, nullptr, &draw});
    specs.push_back({"--env", true, &env, &has_env});
    RETURN_IF_ERROR(parse());
    RETURN_IF_ERROR(ExpectPositionals(command, positionals, 0, "nothing"));
    if (!has_winner) {
      return absl::InvalidArgumentError("rate: missing --winner MU,SIGMA");
    }
    if (!has_loser) {
      return absl::InvalidArgumentError("rate: missing --loser MU,SIGMA");
    }
    RateArgs parsed;
    parsed.draw = draw;
    ASSIGN_OR_RETURN(parsed.winner, ParseRatingArg("--winner", winner));
    ASSIGN_OR_RETURN(parsed.loser, ParseRatingArg("--loser", loser));
    if (has_env) {
      ASSIGN_OR_RETURN(const std::vector<double> v,
                       ParseDoubleList("--env", env, 5, "MU,SIGMA,BETA,TAU,P"));
      parsed.env = TrueSkillEnv{v[0], v[1], v[2], v[3], v[4]};
    }
    *needs_server = false;
    return Runner(
        [parsed](const Context& ctx) { return RunRate(ctx, parsed); });
  }

  return absl::InvalidArgumentError(
      absl::StrCat("unknown command '", command, "'"));
}

int UsageError(std::ostream& err, absl::string_view message) {
  err << "league_ctl: " << message << "\n\n" << LeagueCtlUsage();
  return 2;
}

}  // namespace

std::string LeagueCtlUsage() {
  return absl::StrCat(
      "usage: league_ctl [--endpoint E] [--timeout_ms N] [--curve_keys_dir "
      "DIR] COMMAND [ARGS...]\n"
      "\n"
      "Global options (before or after the command):\n"
      "  --endpoint E     the league_server endpoint (default: $",
      kEndpointEnv, " if set, else ", kLeagueCtlDefaultEndpoint,
      ")\n"
      "  --timeout_ms N   per-request timeout in milliseconds, > 0 "
      "(default ",
      kLeagueCtlDefaultTimeoutMs,
      ")\n"
      "  --curve_keys_dir DIR  the run's CURVE keys (deploy/keys.sh), for a "
      "league\n"
      "                   served off loopback (default: $LUXRL_CURVE_KEYS_DIR)\n"
      "  --help, -h       this text\n"
      "Options take their value as the next argument or after '=' "
      "(--limit=5).\n"
      "\n"
      "Commands:\n"
      "  pool\n"
      "      every entry: id, player, version, env_steps, mu, sigma, "
      "expose, games,\n"
      "      anchor, blob bytes\n"
      "  leaderboard [--limit K]\n"
      "      entries by expose (mu - k sigma) descending, with the win rate "
      "vs the\n"
      "      newest entry\n"
      "  sample [--n K] [--requester ID | --rating MU,SIGMA] "
      "[--mixture SPEC]\n"
      "         [--include_anchors] [--keep_requester]\n"
      "      K opponents (default 1) drawn by the server's sampler and RNG, "
      "and a\n"
      "      count per id when K > 1; SPEC e.g. "
      "\"0.5:pfsp_hard,0.5:paper:latest\"\n"
      "      (default: the server's mixture)\n"
      "  report A B win|draw|loss\n"
      "      reports one game between entries A and B (outcome from A's "
      "view) and\n"
      "      prints their new ratings\n"
      "  get ID -o FILE [--chunk_bytes N]\n"
      "      downloads entry ID's blob (checked against its size and "
      "SHA-256) and\n"
      "      writes FILE atomically (FILE.tmp, then rename)\n"
      "  stats\n"
      "      pool size, anchors, next id, uptime and every counter as "
      "'name value'\n"
      "  register --player P --version V [--env_steps N] "
      "[--config_hash H]\n"
      "           --blob FILE [--max_blob_bytes N] [--mu M --sigma S] "
      "[--anchor]\n"
      "      registers a checkpoint and prints its id; --mu/--sigma give "
      "its initial\n"
      "      rating; --anchor adds a fixed-rating anchor (needs --mu and "
      "--sigma,\n"
      "      --blob optional). FILE is a regular file or a pipe of at most "
      "N bytes\n"
      "      (default ",
      kLeagueCtlDefaultMaxBlobBytes,
      ", a league's default limit)\n"
      "  rate --winner MU,SIGMA --loser MU,SIGMA [--draw]\n"
      "       [--env MU,SIGMA,BETA,TAU,DRAW_PROBABILITY]\n"
      "      local TrueSkill 1 vs 1 update (no server; default env "
      "25,25/3,25/6,\n"
      "      25/300,0.1); prints 'winner MU SIGMA' and 'loser MU SIGMA' "
      "(%.17g);\n"
      "      with --draw the first player is still called winner\n"
      "  help\n"
      "      this text\n"
      "\n"
      "Exit status: 0 success, 1 the request failed (the error is "
      "printed),\n"
      "2 usage error.\n");
}

int RunLeagueCtl(const std::vector<std::string>& args, std::ostream& out,
                 std::ostream& err, zmq::context_t& context) {
  GlobalArgs globals;
  size_t pos = 0;
  if (absl::Status s = ParseOptions(args, &pos, GlobalSpecs(globals),
                                    /*stop_at_positional=*/true, nullptr);
      !s.ok()) {
    return UsageError(err, s.message());
  }
  if (globals.help || (pos < args.size() && args[pos] == "help")) {
    out << LeagueCtlUsage();
    return 0;
  }
  if (pos >= args.size()) return UsageError(err, "missing command");
  const std::string command = args[pos++];
  // `COMMAND --help` prints the usage even when the command's required
  // arguments are missing.
  for (size_t i = pos; i < args.size() && args[i] != "--"; ++i) {
    if (args[i] == "--help" || args[i] == "-h") {
      out << LeagueCtlUsage();
      return 0;
    }
  }

  bool needs_server = true;
  absl::StatusOr<Runner> runner =
      ParseCommand(command, args, pos, globals, &needs_server);
  if (!runner.ok()) return UsageError(err, runner.status().message());

  Context ctx;
  ctx.zmq = &context;
  ctx.out = &out;
  ctx.err = &err;
  if (globals.endpoint_set) {
    ctx.endpoint = globals.endpoint;
  } else if (const char* env = std::getenv(kEndpointEnv);
             env != nullptr && *env != '\0') {
    ctx.endpoint = env;
  } else {
    ctx.endpoint = kLeagueCtlDefaultEndpoint;
  }
  if (globals.timeout_set) {
    absl::StatusOr<int32_t> timeout =
        ParsePositiveInt32("--timeout_ms", globals.timeout_ms);
    if (!timeout.ok()) return UsageError(err, timeout.status().message());
    ctx.timeout_ms = *timeout;
  }
  {
    std::string keys_dir = globals.curve_keys_dir;
    if (const char* env = std::getenv("LUXRL_CURVE_KEYS_DIR");
        !globals.curve_set && env != nullptr) {
      keys_dir = env;
    }
    absl::StatusOr<std::shared_ptr<const net::CurveKeys>> curve =
        net::LoadCurveKeysIfSet(keys_dir);
    if (!curve.ok()) {
      return UsageError(err, absl::StrCat("--curve_keys_dir: ",
                                          curve.status().message()));
    }
    ctx.curve = *std::move(curve);
  }
  if (needs_server) {
    if (absl::Status s = net::ParseEndpoint(ctx.endpoint).status(); !s.ok()) {
      return UsageError(err, absl::StrCat("bad endpoint '", ctx.endpoint,
                                          "': ", s.message()));
    }
  }

  const absl::Status status = (*runner)(ctx);
  if (!status.ok()) {
    PrintError(err, status, needs_server ? ctx.endpoint : "");
    return 1;
  }
  return 0;
}

}  // namespace luxrl::league
