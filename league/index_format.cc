#include "league/index_format.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <set>
#include <string>
#include <string_view>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/util/crc32.h"
#include "common/util/status_macros.h"
#include "common/util/strings.h"
#include "league/league_config.h"
#include "league/payoff.h"
#include "league/records.h"
#include "league/sha256.h"
#include "league/validation.h"
#include "nlohmann/json.hpp"

namespace luxrl::league {
namespace {

using ::luxrl::util::Sv;

using Json = nlohmann::json;

constexpr char kFormat[] = "luxrl-league-index";

// ---------------------------------------------------------------------------
// Parsing: every accessor names the field in its DataLoss error.
// ---------------------------------------------------------------------------

absl::Status Corrupt(std::string_view where, std::string_view what) {
  return IndexCorruptError(where, what);
}

absl::StatusOr<const Json*> Member(const Json& object, const char* key,
                                   const std::string& where) {
  if (!object.is_object()) return Corrupt(where, "expected an object");
  auto it = object.find(key);
  if (it == object.end()) {
    return Corrupt(where, absl::StrCat("missing field \"", key, "\""));
  }
  return &*it;
}

absl::StatusOr<int64_t> GetInt(const Json& object, const char* key,
                               const std::string& where, int64_t min_value) {
  ASSIGN_OR_RETURN(const Json* value, Member(object, key, where));
  const std::string field = absl::StrCat(where, ".", key);
  int64_t result = 0;
  if (value->is_number_unsigned()) {
    const uint64_t u = value->get<uint64_t>();
    if (u > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      return Corrupt(field, "integer out of range");
    }
    result = static_cast<int64_t>(u);
  } else if (value->is_number_integer()) {
    result = value->get<int64_t>();
  } else {
    return Corrupt(field, "expected an integer");
  }
  if (result < min_value) {
    return Corrupt(field,
                   absl::StrCat("must be >= ", min_value, ", got ", result));
  }
  return result;
}

absl::StatusOr<double> GetDouble(const Json& object, const char* key,
                                 const std::string& where) {
  ASSIGN_OR_RETURN(const Json* value, Member(object, key, where));
  if (!value->is_number()) {
    return Corrupt(absl::StrCat(where, ".", key), "expected a number");
  }
  const double result = value->get<double>();
  if (!std::isfinite(result)) {
    return Corrupt(absl::StrCat(where, ".", key), "not finite");
  }
  return result;
}

absl::StatusOr<std::string> GetString(const Json& object, const char* key,
                                      const std::string& where) {
  ASSIGN_OR_RETURN(const Json* value, Member(object, key, where));
  if (!value->is_string()) {
    return Corrupt(absl::StrCat(where, ".", key), "expected a string");
  }
  return value->get<std::string>();
}

absl::StatusOr<bool> GetBool(const Json& object, const char* key,
                             const std::string& where) {
  ASSIGN_OR_RETURN(const Json* value, Member(object, key, where));
  if (!value->is_boolean()) {
    return Corrupt(absl::StrCat(where, ".", key), "expected true or false");
  }
  return value->get<bool>();
}

// A DataLoss copy of an InvalidArgument from the validators.
absl::Status AsCorrupt(const std::string& where, const absl::Status& status) {
  return Corrupt(where, std::string(status.message()));
}

absl::StatusOr<LeagueConfig> ParseConfig(const Json& body) {
  const std::string where = "body.config";
  ASSIGN_OR_RETURN(const Json* c, Member(body, "config", "body"));
  LeagueConfig config;
  ASSIGN_OR_RETURN(config.pool_limit, GetInt(*c, "pool_limit", where, 0));
  ASSIGN_OR_RETURN(std::string eviction, GetString(*c, "eviction", where));
  absl::StatusOr<Eviction> parsed = ParseEviction(eviction);
  if (!parsed.ok()) return AsCorrupt(where + ".eviction", parsed.status());
  config.eviction = *parsed;
  ASSIGN_OR_RETURN(config.payoff_decay, GetDouble(*c, "payoff_decay", where));
  const std::string ts_where = where + ".trueskill";
  ASSIGN_OR_RETURN(const Json* ts, Member(*c, "trueskill", where));
  ASSIGN_OR_RETURN(config.trueskill.mu, GetDouble(*ts, "mu", ts_where));
  ASSIGN_OR_RETURN(config.trueskill.sigma, GetDouble(*ts, "sigma", ts_where));
  ASSIGN_OR_RETURN(config.trueskill.beta, GetDouble(*ts, "beta", ts_where));
  ASSIGN_OR_RETURN(config.trueskill.tau, GetDouble(*ts, "tau", ts_where));
  ASSIGN_OR_RETURN(config.trueskill.draw_probability,
                   GetDouble(*ts, "draw_probability", ts_where));
  if (absl::Status s = config.Validate(); !s.ok()) return AsCorrupt(where, s);
  return config;
}

absl::StatusOr<Entry> ParseEntry(const Json& e, const std::string& where,
                                 const TrueSkillEnv& env) {
  Entry entry;
  ASSIGN_OR_RETURN(entry.id, GetInt(e, "id", where, 0));
  ASSIGN_OR_RETURN(entry.player_id, GetString(e, "player_id", where));
  ASSIGN_OR_RETURN(entry.policy_version, GetInt(e, "policy_version", where, 0));
  ASSIGN_OR_RETURN(entry.env_steps, GetInt(e, "env_steps", where, 0));
  ASSIGN_OR_RETURN(entry.config_hash, GetString(e, "config_hash", where));
  ASSIGN_OR_RETURN(entry.blob_sha256, GetString(e, "blob_sha256", where));
  ASSIGN_OR_RETURN(entry.blob_size, GetInt(e, "blob_size", where, 0));
  ASSIGN_OR_RETURN(entry.created_order, GetInt(e, "created_order", where, 0));
  ASSIGN_OR_RETURN(entry.rating.mu, GetDouble(e, "mu", where));
  ASSIGN_OR_RETURN(entry.rating.sigma, GetDouble(e, "sigma", where));
  ASSIGN_OR_RETURN(entry.games, GetInt(e, "games", where, 0));
  ASSIGN_OR_RETURN(entry.anchor, GetBool(e, "anchor", where));
  if (absl::Status s = ValidateInfo({entry.player_id, entry.policy_version,
                                     entry.env_steps, entry.config_hash});
      !s.ok()) {
    return AsCorrupt(where, s);
  }
  if (!IsSha256Hex(entry.blob_sha256)) {
    return Corrupt(where + ".blob_sha256", "expected 64 lower-case hex digits");
  }
  if (absl::Status s = ValidateStoredRating(env, entry.rating, "rating");
      !s.ok()) {
    return AsCorrupt(where, s);
  }
  return entry;
}

absl::StatusOr<LeagueCounters> ParseCounters(const Json& body) {
  const std::string where = "body.counters";
  ASSIGN_OR_RETURN(const Json* c, Member(body, "counters", "body"));
  LeagueCounters counters;
  ASSIGN_OR_RETURN(counters.registered, GetInt(*c, "registered", where, 0));
  ASSIGN_OR_RETURN(counters.anchors_added,
                   GetInt(*c, "anchors_added", where, 0));
  ASSIGN_OR_RETURN(counters.removed, GetInt(*c, "removed", where, 0));
  ASSIGN_OR_RETURN(counters.evicted, GetInt(*c, "evicted", where, 0));
  ASSIGN_OR_RETURN(counters.games_reported,
                   GetInt(*c, "games_reported", where, 0));
  ASSIGN_OR_RETURN(counters.reports_rejected,
                   GetInt(*c, "reports_rejected", where, 0));
  ASSIGN_OR_RETURN(counters.requests_rejected,
                   GetInt(*c, "requests_rejected", where, 0));
  return counters;
}

absl::StatusOr<PayoffSnapshot> ParsePayoff(const Json& body) {
  const std::string where = "body.payoff";
  ASSIGN_OR_RETURN(const Json* p, Member(body, "payoff", "body"));
  PayoffSnapshot snapshot;
  ASSIGN_OR_RETURN(snapshot.decay, GetDouble(*p, "decay", where));
  ASSIGN_OR_RETURN(const Json* rows, Member(*p, "rows", where));
  if (!rows->is_array()) return Corrupt(where + ".rows", "expected an array");
  snapshot.rows.reserve(rows->size());
  for (size_t i = 0; i < rows->size(); ++i) {
    const Json& row = (*rows)[i];
    const std::string row_where = absl::StrCat(where, ".rows[", i, "]");
    if (!row.is_array() || row.size() != 5) {
      return Corrupt(row_where, "expected [a, b, wins, draws, losses]");
    }
    for (int k = 0; k < 2; ++k) {
      if (!row[k].is_number_integer() ||
          (row[k].is_number_unsigned() &&
           row[k].get<uint64_t>() >
               static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))) {
        return Corrupt(row_where, "ids must be integers");
      }
    }
    for (int k = 2; k < 5; ++k) {
      if (!row[k].is_number() || !std::isfinite(row[k].get<double>())) {
        return Corrupt(row_where, "counts must be finite numbers");
      }
    }
    snapshot.rows.push_back({row[0].get<int64_t>(), row[1].get<int64_t>(),
                             row[2].get<double>(), row[3].get<double>(),
                             row[4].get<double>()});
  }
  return snapshot;
}

// ---------------------------------------------------------------------------
// Index serialization.
// ---------------------------------------------------------------------------

// Index text, written by hand (several times faster than building a Json
// value and dumping it; the index is rewritten on every mutation). Compact
// JSON with sorted keys, the layout nlohmann's dump() gives too.

// Shortest text that reads back to the same double; always with a '.' or
// an exponent, so it reads back as a floating-point number (and -0.0 keeps
// its sign). Only finite values reach here (validated ratings and counts).
void AppendDouble(std::string* out, double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  const std::string_view text(buffer, static_cast<size_t>(result.ptr - buffer));
  out->append(text);
  if (text.find_first_of(".e") == std::string_view::npos) out->append(".0");
}

// Strings are validated printable ASCII; only '"' and '\' need escapes (any
// other byte is escaped too, to be safe).
void AppendString(std::string* out, std::string_view text) {
  out->push_back('"');
  for (char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out->push_back('\\');
      out->push_back(c);
    } else if (u < 0x20 || u > 0x7e) {
      static constexpr char kHex[] = "0123456789abcdef";
      out->append("\\u00");
      out->push_back(kHex[u >> 4]);
      out->push_back(kHex[u & 0xf]);
    } else {
      out->push_back(c);
    }
  }
  out->push_back('"');
}

void AppendKey(std::string* out, std::string_view key, bool first = false) {
  if (!first) out->push_back(',');
  AppendString(out, key);
  out->push_back(':');
}

void AppendIntField(std::string* out, std::string_view key, int64_t value,
                    bool first = false) {
  AppendKey(out, key, first);
  absl::StrAppend(out, value);
}

void AppendDoubleField(std::string* out, std::string_view key, double value,
                       bool first = false) {
  AppendKey(out, key, first);
  AppendDouble(out, value);
}

void AppendStringField(std::string* out, std::string_view key,
                       std::string_view value, bool first = false) {
  AppendKey(out, key, first);
  AppendString(out, value);
}

void AppendConfig(std::string* out, const LeagueConfig& config) {
  out->push_back('{');
  AppendStringField(out, "eviction", EvictionName(config.eviction), true);
  AppendDoubleField(out, "payoff_decay", config.payoff_decay);
  AppendIntField(out, "pool_limit", config.pool_limit);
  AppendKey(out, "trueskill");
  out->push_back('{');
  AppendDoubleField(out, "beta", config.trueskill.beta, true);
  AppendDoubleField(out, "draw_probability", config.trueskill.draw_probability);
  AppendDoubleField(out, "mu", config.trueskill.mu);
  AppendDoubleField(out, "sigma", config.trueskill.sigma);
  AppendDoubleField(out, "tau", config.trueskill.tau);
  out->append("}}");
}

void AppendCounters(std::string* out, const LeagueCounters& counters) {
  out->push_back('{');
  AppendIntField(out, "anchors_added", counters.anchors_added, true);
  AppendIntField(out, "evicted", counters.evicted);
  AppendIntField(out, "games_reported", counters.games_reported);
  AppendIntField(out, "registered", counters.registered);
  AppendIntField(out, "removed", counters.removed);
  AppendIntField(out, "reports_rejected", counters.reports_rejected);
  AppendIntField(out, "requests_rejected", counters.requests_rejected);
  out->push_back('}');
}

void AppendEntry(std::string* out, const Entry& entry) {
  out->push_back('{');
  AppendKey(out, "anchor", true);
  out->append(entry.anchor ? "true" : "false");
  AppendStringField(out, "blob_sha256", entry.blob_sha256);
  AppendIntField(out, "blob_size", entry.blob_size);
  AppendStringField(out, "config_hash", entry.config_hash);
  AppendIntField(out, "created_order", entry.created_order);
  AppendIntField(out, "env_steps", entry.env_steps);
  AppendIntField(out, "games", entry.games);
  AppendIntField(out, "id", entry.id);
  AppendDoubleField(out, "mu", entry.rating.mu);
  AppendStringField(out, "player_id", entry.player_id);
  AppendIntField(out, "policy_version", entry.policy_version);
  AppendDoubleField(out, "sigma", entry.rating.sigma);
  out->push_back('}');
}

void AppendPayoff(std::string* out, const PayoffTable& payoff) {
  const PayoffSnapshot snapshot = payoff.Snapshot();
  out->push_back('{');
  AppendDoubleField(out, "decay", snapshot.decay, true);
  AppendKey(out, "rows");
  out->push_back('[');
  for (size_t i = 0; i < snapshot.rows.size(); ++i) {
    const PayoffRow& row = snapshot.rows[i];
    if (i > 0) out->push_back(',');
    absl::StrAppend(out, "[", row.a, ",", row.b, ",");
    AppendDouble(out, row.wins);
    out->push_back(',');
    AppendDouble(out, row.draws);
    out->push_back(',');
    AppendDouble(out, row.losses);
    out->push_back(']');
  }
  out->append("]}");
}

// The checksummed body is the raw text between these two.
constexpr std::string_view kBodyPrefix = "{\"body\":";
constexpr std::string_view kBodyEnd = ",\"body_crc32\":\"";

// CRC-32 (zlib's) of the body as 8 lower-case hex digits: catches torn or
// flipped bytes at ~20x the speed of SHA-256 (the index is rewritten on
// every mutation; blobs keep SHA-256 as their name).
std::string BodyChecksum(std::string_view body) {
  char hex[9];
  std::snprintf(hex, sizeof(hex), "%08lx",
                static_cast<unsigned long>(util::Crc32(body)));
  return hex;
}

absl::StatusOr<LoadedIndex> ParseIndexJson(const std::string& text) {
  Json index;
  try {
    index = Json::parse(text);
  } catch (const Json::exception& e) {  // parse_error, out_of_range (1e999)
    return absl::DataLossError(
        absl::StrCat(kIndexFileName, " is not valid JSON (", text.size(),
                     " bytes; truncated or corrupt): ", e.what()));
  }
  ASSIGN_OR_RETURN(std::string format, GetString(index, "format", "top"));
  if (format != kFormat) {
    return Corrupt("top.format", absl::StrCat("expected \"", kFormat,
                                              "\", got \"", format, "\""));
  }
  ASSIGN_OR_RETURN(int64_t version, GetInt(index, "version", "top", 0));
  if (version < 1 || version > kIndexFormatVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat(kIndexFileName, " has format version ", version,
                     "; this build reads versions 1 to ", kIndexFormatVersion));
  }
  ASSIGN_OR_RETURN(std::string checksum, GetString(index, "body_crc32", "top"));
  ASSIGN_OR_RETURN(const Json* body, Member(index, "body", "top"));
  if (!body->is_object()) return Corrupt("body", "expected an object");
  // The checksum covers the body's raw bytes. Inside the body every '"' of
  // a string value is escaped, so the last kBodyEnd is the top-level key.
  const size_t body_end = text.rfind(kBodyEnd);
  if (text.compare(0, kBodyPrefix.size(), kBodyPrefix) != 0 ||
      body_end == std::string::npos || body_end < kBodyPrefix.size()) {
    return Corrupt("top",
                   "unexpected layout; the body checksum cannot be checked");
  }
  if (BodyChecksum(std::string_view(text).substr(
          kBodyPrefix.size(), body_end - kBodyPrefix.size())) != checksum) {
    return Corrupt("body",
                   "checksum mismatch (body_crc32); the file is corrupt "
                   "or was edited by hand");
  }

  LoadedIndex loaded;
  loaded.version = version;
  if (version >= 2) {
    ASSIGN_OR_RETURN(loaded.generation,
                     GetInt(*body, "journal_generation", "body", 0));
  } else if (body->contains("journal_generation")) {
    return Corrupt("body.journal_generation", "not part of format version 1");
  }
  ASSIGN_OR_RETURN(LeagueConfig config, ParseConfig(*body));
  LeagueState state;
  ASSIGN_OR_RETURN(state.next_id, GetInt(*body, "next_id", "body", 0));
  ASSIGN_OR_RETURN(state.counters, ParseCounters(*body));

  ASSIGN_OR_RETURN(const Json* entries, Member(*body, "entries", "body"));
  if (!entries->is_array()) {
    return Corrupt("body.entries", "expected an array");
  }
  std::set<std::pair<std::string, int64_t>> versions;
  int64_t non_anchors = 0;
  for (size_t i = 0; i < entries->size(); ++i) {
    const std::string where = absl::StrCat("body.entries[", i, "]");
    ASSIGN_OR_RETURN(Entry entry,
                     ParseEntry((*entries)[i], where, config.trueskill));
    if (!state.entries.empty() && entry.id <= state.entries.rbegin()->first) {
      return Corrupt(where + ".id", "ids must be strictly increasing");
    }
    if (entry.id >= state.next_id || entry.created_order >= state.next_id) {
      return Corrupt(where, absl::StrCat("id and created_order must be < "
                                         "next_id (",
                                         state.next_id, ")"));
    }
    if (!versions.emplace(entry.player_id, entry.policy_version).second) {
      return Corrupt(where,
                     absl::StrCat("duplicate player_id \"", entry.player_id,
                                  "\" version ", entry.policy_version));
    }
    non_anchors += entry.anchor ? 0 : 1;
    state.entries.emplace(entry.id, std::move(entry));
  }
  if (config.pool_limit > 0 && non_anchors > config.pool_limit) {
    return Corrupt("body.entries", absl::StrCat(non_anchors,
                                                " non-anchor entries exceed "
                                                "pool_limit ",
                                                config.pool_limit));
  }

  ASSIGN_OR_RETURN(PayoffSnapshot snapshot, ParsePayoff(*body));
  if (snapshot.decay != config.payoff_decay) {
    return Corrupt("body.payoff.decay",
                   absl::StrCat(snapshot.decay, " differs from config ",
                                config.payoff_decay));
  }
  for (size_t i = 0; i < snapshot.rows.size(); ++i) {
    for (int64_t id : {snapshot.rows[i].a, snapshot.rows[i].b}) {
      if (state.entries.count(id) == 0) {
        return Corrupt(absl::StrCat("body.payoff.rows[", i, "]"),
                       absl::StrCat("unknown entry id ", id));
      }
    }
  }
  absl::StatusOr<PayoffTable> payoff = PayoffTable::FromSnapshot(snapshot);
  if (!payoff.ok()) return AsCorrupt("body.payoff", payoff.status());
  state.payoff = *std::move(payoff);
  loaded.config = config;
  loaded.state = std::move(state);
  return loaded;
}

}  // namespace

absl::Status IndexCorruptError(std::string_view where, std::string_view what) {
  return absl::DataLossError(
      absl::StrCat(kIndexFileName, ": ", Sv(where), ": ", Sv(what)));
}

bool LeagueCounters::operator==(const LeagueCounters& other) const {
  return registered == other.registered &&
         anchors_added == other.anchors_added && removed == other.removed &&
         evicted == other.evicted && games_reported == other.games_reported &&
         reports_rejected == other.reports_rejected &&
         requests_rejected == other.requests_rejected;
}

std::string SerializeIndex(const LeagueConfig& config, const LeagueState& state,
                           int64_t generation) {
  std::string body;
  body.reserve(256 + 320 * state.entries.size() +
               80 * state.payoff.num_pairs());
  body.push_back('{');
  AppendKey(&body, "config", true);
  AppendConfig(&body, config);
  AppendKey(&body, "counters");
  AppendCounters(&body, state.counters);
  AppendKey(&body, "entries");
  body.push_back('[');
  bool first = true;
  for (const auto& [id, entry] : state.entries) {
    if (!first) body.push_back(',');
    first = false;
    AppendEntry(&body, entry);
  }
  body.push_back(']');
  AppendIntField(&body, "journal_generation", generation);
  AppendIntField(&body, "next_id", state.next_id);
  AppendKey(&body, "payoff");
  AppendPayoff(&body, state.payoff);
  body.push_back('}');
  // {"body", "body_crc32", "format", "version"}, keys sorted.
  return absl::StrCat(Sv(kBodyPrefix), body, Sv(kBodyEnd), BodyChecksum(body),
                      "\",\"format\":\"", kFormat,
                      "\",\"version\":", kIndexFormatVersion, "}\n");
}

absl::StatusOr<LoadedIndex> ParseIndex(const std::string& text) {
  // The accessors check types before every get<>(), so nothing below should
  // throw; the catch is a last line of defence against a corrupt file.
  try {
    return ParseIndexJson(text);
  } catch (const Json::exception& e) {
    return absl::DataLossError(
        absl::StrCat(kIndexFileName, " is corrupt: ", e.what()));
  }
}

}  // namespace luxrl::league
