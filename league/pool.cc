#include "league/pool.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/util/check.h"
#include "common/util/status_macros.h"
#include "league/payoff.h"
#include "league/sampling.h"
#include "league/sha256.h"
#include "league/trueskill.h"
#include "nlohmann/json.hpp"
#include "zlib.h"

namespace luxrl::league {
namespace {

using Json = nlohmann::json;

// The Debian abseil build does not alias absl::string_view to std's.
absl::string_view Sv(std::string_view s) { return {s.data(), s.size()}; }

constexpr char kIndexName[] = "index.json";
constexpr char kBlobDir[] = "blobs";
constexpr char kLockName[] = "LOCK";
constexpr char kTempSuffix[] = ".tmp";
constexpr char kFormat[] = "luxrl-league-index";
// Written; version 1 (no journal) is still read.
constexpr int64_t kFormatVersion = 2;
constexpr char kJournalPrefix[] = "journal.";
// Journal records (see pool.h): the bytes "LXJ1" read as a little-endian
// u32, then the payload length and the CRC.
constexpr std::string_view kRecordMagicBytes = "LXJ1";
constexpr uint32_t kRecordMagic = 0x314a584c;
static_assert(kRecordMagic == (uint32_t{'L'} | uint32_t{'X'} << 8 |
                               uint32_t{'J'} << 16 | uint32_t{'1'} << 24));
constexpr size_t kRecordHeaderBytes = 12;
constexpr size_t kRecordFixedPayloadBytes = 20;  // two u64 + u32 count
constexpr size_t kRecordReportBytes = 17;        // i64 a, i64 b, u8 outcome
constexpr size_t kMaxRecordPayloadBytes = size_t{16} << 20;
constexpr size_t kMaxPlayerIdBytes = 256;
constexpr size_t kMaxConfigHashBytes = 256;

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.substr(s.size() - suffix.size()) == suffix;
}

// ---------------------------------------------------------------------------
// POSIX file system.
// ---------------------------------------------------------------------------

absl::Status PosixError(std::string_view op, const std::string& path,
                        int error_number) {
  return absl::ErrnoToStatus(error_number, absl::StrCat(Sv(op), " ", path));
}

std::string Dirname(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

absl::Status SyncDir(const std::string& dir) {
  const int fd = open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return PosixError("open folder", dir, errno);
  absl::Status status;
  if (fsync(fd) != 0) status = PosixError("fsync folder", dir, errno);
  close(fd);
  return status;
}

absl::Status WriteAll(int fd, std::string_view data, const std::string& path) {
  while (!data.empty()) {
    const ssize_t n = write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return PosixError("write", path, errno);
    }
    data.remove_prefix(static_cast<size_t>(n));
  }
  return absl::OkStatus();
}

class PosixFileLock : public FileLock {
 public:
  explicit PosixFileLock(int fd) : fd_(fd) {}
  ~PosixFileLock() override { close(fd_); }  // releases the flock

 private:
  int fd_;
};

class PosixAppendFile : public AppendFile {
 public:
  PosixAppendFile(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  ~PosixAppendFile() override { close(fd_); }

  absl::Status Append(std::string_view data) override {
    return WriteAll(fd_, data, path_);
  }
  absl::Status Sync() override {
    if (fdatasync(fd_) != 0) return PosixError("fdatasync", path_, errno);
    return absl::OkStatus();
  }

 private:
  int fd_;
  std::string path_;
};

class PosixFs : public FileSystem {
 public:
  absl::Status CreateDir(const std::string& path) override {
    if (path.empty()) return absl::InvalidArgumentError("empty folder path");
    // Every prefix that ends before a '/', then the path itself.
    for (size_t end = path.find('/', 1);; end = path.find('/', end + 1)) {
      const std::string prefix =
          end == std::string::npos ? path : path.substr(0, end);
      if (!prefix.empty() && prefix.back() != '/') {
        if (mkdir(prefix.c_str(), 0755) == 0) {
          RETURN_IF_ERROR(SyncDir(Dirname(prefix)));
        } else if (errno == EEXIST) {
          struct stat st;
          if (stat(prefix.c_str(), &st) != 0) {
            return PosixError("stat", prefix, errno);
          }
          if (!S_ISDIR(st.st_mode)) {
            return absl::FailedPreconditionError(
                absl::StrCat(prefix, " exists and is not a folder"));
          }
        } else {
          return PosixError("mkdir", prefix, errno);
        }
      }
      if (end == std::string::npos) break;
    }
    return absl::OkStatus();
  }

  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override {
    const std::string temp = path + kTempSuffix;
    const int fd =
        open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return PosixError("open", temp, errno);
    absl::Status status = WriteAll(fd, data, temp);
    if (status.ok() && fsync(fd) != 0)
      status = PosixError("fsync", temp, errno);
    if (close(fd) != 0 && status.ok())
      status = PosixError("close", temp, errno);
    if (status.ok() && rename(temp.c_str(), path.c_str()) != 0) {
      status = PosixError(absl::StrCat("rename to ", path), temp, errno);
    }
    if (!status.ok()) {
      unlink(temp.c_str());
      return status;
    }
    return SyncDir(Dirname(path));
  }

  absl::StatusOr<std::string> ReadFile(const std::string& path) override {
    const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    std::string data;
    absl::Status status;
    struct stat st;
    if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) {
      data.reserve(static_cast<size_t>(st.st_size));
    }
    char buffer[1 << 16];
    while (true) {
      const ssize_t n = read(fd, buffer, sizeof(buffer));
      if (n < 0) {
        if (errno == EINTR) continue;
        status = PosixError("read", path, errno);
        break;
      }
      if (n == 0) break;
      data.append(buffer, static_cast<size_t>(n));
    }
    close(fd);
    if (!status.ok()) return status;
    return data;
  }

  absl::StatusOr<int64_t> FileSize(const std::string& path) override {
    struct stat st;
    if (stat(path.c_str(), &st) != 0) return PosixError("stat", path, errno);
    if (!S_ISREG(st.st_mode)) {
      return absl::FailedPreconditionError(
          absl::StrCat(path, " is not a regular file"));
    }
    return static_cast<int64_t>(st.st_size);
  }

  absl::Status Delete(const std::string& path) override {
    if (unlink(path.c_str()) != 0) return PosixError("unlink", path, errno);
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<std::string>> List(
      const std::string& dir) override {
    DIR* d = opendir(dir.c_str());
    if (d == nullptr) return PosixError("opendir", dir, errno);
    std::vector<std::string> names;
    errno = 0;
    while (const dirent* e = readdir(d)) {
      const std::string_view name = e->d_name;
      if (name != "." && name != "..") names.emplace_back(name);
    }
    const int error_number = errno;
    closedir(d);
    if (error_number != 0) return PosixError("readdir", dir, error_number);
    std::sort(names.begin(), names.end());
    return names;
  }

  absl::StatusOr<std::unique_ptr<FileLock>> Lock(
      const std::string& path) override {
    const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return PosixError("open", path, errno);
    if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int error_number = errno;
      close(fd);
      if (error_number == EWOULDBLOCK) {
        return absl::FailedPreconditionError(absl::StrCat(
            path,
            " is locked: the league folder is already open (in this "
            "or another process)"));
      }
      return PosixError("flock", path, error_number);
    }
    return std::make_unique<PosixFileLock>(fd);
  }

  absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) override {
    const int fd =
        open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC,
             0644);
    if (fd < 0) return PosixError("open", path, errno);
    auto file = std::make_unique<PosixAppendFile>(fd, path);
    RETURN_IF_ERROR(SyncDir(Dirname(path)));
    return file;
  }

  absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) override {
    const int fd = open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    return std::make_unique<PosixAppendFile>(fd, path);
  }

  absl::Status Truncate(const std::string& path, int64_t size) override {
    const int fd = open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return PosixError("open", path, errno);
    absl::Status status;
    if (ftruncate(fd, static_cast<off_t>(size)) != 0) {
      status = PosixError("ftruncate", path, errno);
    } else if (fsync(fd) != 0) {
      status = PosixError("fsync", path, errno);
    }
    close(fd);
    return status;
  }
};

// ---------------------------------------------------------------------------
// Validation of inputs.
// ---------------------------------------------------------------------------

absl::Status ValidateText(std::string_view text, const char* what,
                          size_t min_bytes, size_t max_bytes) {
  if (text.size() < min_bytes || text.size() > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " must have ", min_bytes, "..", max_bytes,
                     " bytes, got ", text.size()));
  }
  for (size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " must be printable ASCII; byte ", i, " is ",
                       static_cast<int>(c)));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateInfo(const CheckpointInfo& info) {
  RETURN_IF_ERROR(
      ValidateText(info.player_id, "player_id", 1, kMaxPlayerIdBytes));
  RETURN_IF_ERROR(
      ValidateText(info.config_hash, "config_hash", 0, kMaxConfigHashBytes));
  if (info.policy_version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("policy_version must be >= 0, got ", info.policy_version));
  }
  if (info.env_steps < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("env_steps must be >= 0, got ", info.env_steps));
  }
  return absl::OkStatus();
}

absl::Status ValidateRating(const Rating& rating, const char* what) {
  if (!std::isfinite(rating.mu) ||
      !(std::isfinite(rating.sigma) && rating.sigma > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " needs a finite mu and a finite sigma > 0, got (",
                     rating.mu, ", ", rating.sigma, ")"));
  }
  return absl::OkStatus();
}

// Entry order for eviction and recency: created_order, then id.
bool Older(const Entry& x, const Entry& y) {
  return x.created_order != y.created_order ? x.created_order < y.created_order
                                            : x.id < y.id;
}

// ---------------------------------------------------------------------------
// Index parsing: every accessor names the field in its DataLoss error.
// ---------------------------------------------------------------------------

absl::Status Corrupt(std::string_view where, std::string_view what) {
  return absl::DataLossError(
      absl::StrCat(kIndexName, ": ", Sv(where), ": ", Sv(what)));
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

absl::StatusOr<Entry> ParseEntry(const Json& e, const std::string& where) {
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
  if (absl::Status s = ValidateRating(entry.rating, "rating"); !s.ok()) {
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
  uLong crc = crc32(0L, Z_NULL, 0);
  while (!body.empty()) {
    const uInt n = static_cast<uInt>(std::min<size_t>(body.size(), 1u << 30));
    crc = crc32(crc, reinterpret_cast<const Bytef*>(body.data()), n);
    body.remove_prefix(n);
  }
  char hex[9];
  std::snprintf(hex, sizeof(hex), "%08lx", static_cast<unsigned long>(crc));
  return hex;
}

// ---------------------------------------------------------------------------
// Journal records (layout in pool.h).
// ---------------------------------------------------------------------------

void PutU32(std::string* out, uint32_t value) {
  for (int i = 0; i < 4; ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  }
}

void PutU64(std::string* out, uint64_t value) {
  for (int i = 0; i < 8; ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  }
}

// Little-endian integers at `pos`; the caller checks the bounds.
uint32_t GetU32(std::string_view text, size_t pos) {
  uint32_t value = 0;
  for (int i = 0; i < 4; ++i) {
    value |= static_cast<uint32_t>(static_cast<unsigned char>(text[pos + i]))
             << (8 * i);
  }
  return value;
}

uint64_t GetU64(std::string_view text, size_t pos) {
  uint64_t value = 0;
  for (int i = 0; i < 8; ++i) {
    value |= static_cast<uint64_t>(static_cast<unsigned char>(text[pos + i]))
             << (8 * i);
  }
  return value;
}

// The record CRC: zlib's CRC-32 of the 4 length bytes, then the payload
// (at most kMaxRecordPayloadBytes, so one crc32 call each).
uint32_t RecordCrc(std::string_view length_bytes, std::string_view payload) {
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(length_bytes.data()),
              static_cast<uInt>(length_bytes.size()));
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()),
              static_cast<uInt>(payload.size()));
  return static_cast<uint32_t>(crc);
}

uint8_t OutcomeByte(Outcome outcome) {
  switch (outcome) {
    case Outcome::kWin:
      return 0;
    case Outcome::kDraw:
      return 1;
    case Outcome::kLoss:
      return 2;
  }
  LUXRL_CHECK(false);
  return 0;
}

std::optional<Outcome> OutcomeFromByte(uint8_t byte) {
  switch (byte) {
    case 0:
      return Outcome::kWin;
    case 1:
      return Outcome::kDraw;
    case 2:
      return Outcome::kLoss;
    default:
      return std::nullopt;
  }
}

size_t RecordPayloadBytes(size_t reports) {
  return kRecordFixedPayloadBytes + kRecordReportBytes * reports;
}

std::string EncodeRecord(const std::vector<Report>& reports,
                         const LeagueCounters& counters) {
  const size_t payload_bytes = RecordPayloadBytes(reports.size());
  LUXRL_CHECK(!reports.empty() && payload_bytes <= kMaxRecordPayloadBytes);
  std::string record;
  record.reserve(kRecordHeaderBytes + payload_bytes);
  PutU32(&record, kRecordMagic);
  PutU32(&record, static_cast<uint32_t>(payload_bytes));
  PutU32(&record, 0);  // the CRC, below
  PutU64(&record, static_cast<uint64_t>(counters.reports_rejected));
  PutU64(&record, static_cast<uint64_t>(counters.requests_rejected));
  PutU32(&record, static_cast<uint32_t>(reports.size()));
  for (const Report& report : reports) {
    PutU64(&record, static_cast<uint64_t>(report.a));
    PutU64(&record, static_cast<uint64_t>(report.b));
    record.push_back(static_cast<char>(OutcomeByte(report.outcome)));
  }
  LUXRL_CHECK(record.size() == kRecordHeaderBytes + payload_bytes);
  const std::string_view view = record;
  const uint32_t crc =
      RecordCrc(view.substr(4, 4), view.substr(kRecordHeaderBytes));
  for (int i = 0; i < 4; ++i) {
    record[8 + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
  }
  return record;
}

// Whether an intact record starts at `pos`: a whole header with the magic,
// a length within the limit, the whole payload, a matching CRC. Then sets
// `payload` and `end` (the offset after it).
bool IntactRecordAt(std::string_view text, size_t pos,
                    std::string_view* payload, size_t* end) {
  if (pos > text.size() || text.size() - pos < kRecordHeaderBytes) {
    return false;
  }
  if (GetU32(text, pos) != kRecordMagic) return false;
  const size_t length = GetU32(text, pos + 4);
  if (length > kMaxRecordPayloadBytes ||
      text.size() - pos - kRecordHeaderBytes < length) {
    return false;
  }
  const std::string_view body = text.substr(pos + kRecordHeaderBytes, length);
  if (RecordCrc(text.substr(pos + 4, 4), body) != GetU32(text, pos + 8)) {
    return false;
  }
  *payload = body;
  *end = pos + kRecordHeaderBytes + length;
  return true;
}

struct DecodedRecord {
  int64_t reports_rejected = 0;
  int64_t requests_rejected = 0;
  std::vector<Report> reports;
};

// The payload of an intact record; DataLoss (without the file and offset)
// for a layout the writer never produces.
absl::StatusOr<DecodedRecord> DecodeRecord(std::string_view payload) {
  if (payload.size() < kRecordFixedPayloadBytes) {
    return absl::DataLossError(
        absl::StrCat("record payload of ", payload.size(),
                     " bytes is shorter than its fixed part"));
  }
  const uint64_t reports_rejected = GetU64(payload, 0);
  const uint64_t requests_rejected = GetU64(payload, 8);
  const size_t count = GetU32(payload, 16);
  if (count == 0) return absl::DataLossError("record without reports");
  if (payload.size() != RecordPayloadBytes(count)) {
    return absl::DataLossError(
        absl::StrCat("record payload of ", payload.size(), " bytes for ", count,
                     " reports (expected ", RecordPayloadBytes(count), ")"));
  }
  constexpr uint64_t kMax = std::numeric_limits<int64_t>::max();
  if (reports_rejected > kMax || requests_rejected > kMax) {
    return absl::DataLossError("record counter out of range");
  }
  DecodedRecord record;
  record.reports_rejected = static_cast<int64_t>(reports_rejected);
  record.requests_rejected = static_cast<int64_t>(requests_rejected);
  record.reports.reserve(count);
  for (size_t i = 0; i < count; ++i) {
    const size_t pos = kRecordFixedPayloadBytes + kRecordReportBytes * i;
    const uint8_t byte = static_cast<uint8_t>(payload[pos + 16]);
    const std::optional<Outcome> outcome = OutcomeFromByte(byte);
    if (!outcome.has_value()) {
      return absl::DataLossError(absl::StrCat("report ", i,
                                              " has an unknown outcome byte ",
                                              static_cast<int>(byte)));
    }
    record.reports.push_back(
        Report{static_cast<int64_t>(GetU64(payload, pos)),
               static_cast<int64_t>(GetU64(payload, pos + 8)), *outcome});
  }
  return record;
}

// The generation of a file named journal.<G> (decimal, no leading zeros);
// nullopt for other names.
std::optional<int64_t> JournalGenerationOf(std::string_view name) {
  const std::string_view prefix = kJournalPrefix;
  if (name.substr(0, prefix.size()) != prefix) return std::nullopt;
  const std::string_view digits = name.substr(prefix.size());
  if (digits.empty() || digits.size() > 18 ||
      (digits.size() > 1 && digits[0] == '0')) {
    return std::nullopt;
  }
  int64_t value = 0;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
    value = value * 10 + (c - '0');
  }
  return value;
}

std::string JournalPathFor(const std::string& folder, int64_t generation) {
  return absl::StrCat(folder, "/", kJournalPrefix, generation);
}

std::string DescribeConfigDifference(const LeagueConfig& stored,
                                     const LeagueConfig& wanted) {
  std::string out;
  auto add = [&out](const char* name, const auto& a, const auto& b) {
    if (a == b) return;
    absl::StrAppend(&out, out.empty() ? "" : ", ", name, " ", a,
                    " (stored) vs ", b, " (options)");
  };
  add("pool_limit", stored.pool_limit, wanted.pool_limit);
  add("eviction", Sv(EvictionName(stored.eviction)),
      Sv(EvictionName(wanted.eviction)));
  add("payoff_decay", stored.payoff_decay, wanted.payoff_decay);
  add("trueskill.mu", stored.trueskill.mu, wanted.trueskill.mu);
  add("trueskill.sigma", stored.trueskill.sigma, wanted.trueskill.sigma);
  add("trueskill.beta", stored.trueskill.beta, wanted.trueskill.beta);
  add("trueskill.tau", stored.trueskill.tau, wanted.trueskill.tau);
  add("trueskill.draw_probability", stored.trueskill.draw_probability,
      wanted.trueskill.draw_probability);
  return out;
}

}  // namespace

FileSystem* PosixFileSystem() {
  static FileSystem* const fs = new PosixFs();
  return fs;
}

std::string_view EvictionName(Eviction eviction) {
  switch (eviction) {
    case Eviction::kFifo:
      return "fifo";
    case Eviction::kLowestRating:
      return "lowest_rating";
  }
  return "unknown";
}

absl::StatusOr<Eviction> ParseEviction(std::string_view name) {
  if (name == "fifo") return Eviction::kFifo;
  if (name == "lowest_rating") return Eviction::kLowestRating;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown eviction \"", Sv(name),
                   "\"; expected one of: fifo, lowest_rating"));
}

absl::Status LeagueConfig::Validate() const {
  if (pool_limit < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "pool_limit must be >= 0 (0 = no limit), got ", pool_limit));
  }
  if (eviction != Eviction::kFifo && eviction != Eviction::kLowestRating) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown eviction value ", static_cast<int>(eviction)));
  }
  if (absl::Status s = trueskill.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad TrueSkill env: ", s.message()));
  }
  if (absl::StatusOr<PayoffTable> t = PayoffTable::Create(payoff_decay);
      !t.ok()) {
    return t.status();
  }
  return absl::OkStatus();
}

bool LeagueConfig::operator==(const LeagueConfig& other) const {
  return pool_limit == other.pool_limit && eviction == other.eviction &&
         payoff_decay == other.payoff_decay &&
         trueskill.mu == other.trueskill.mu &&
         trueskill.sigma == other.trueskill.sigma &&
         trueskill.beta == other.trueskill.beta &&
         trueskill.tau == other.trueskill.tau &&
         trueskill.draw_probability == other.trueskill.draw_probability;
}

bool Entry::operator==(const Entry& other) const {
  return id == other.id && player_id == other.player_id &&
         policy_version == other.policy_version &&
         env_steps == other.env_steps && config_hash == other.config_hash &&
         blob_sha256 == other.blob_sha256 && blob_size == other.blob_size &&
         created_order == other.created_order && rating.mu == other.rating.mu &&
         rating.sigma == other.rating.sigma && games == other.games &&
         anchor == other.anchor;
}

bool LeagueCounters::operator==(const LeagueCounters& other) const {
  return registered == other.registered &&
         anchors_added == other.anchors_added && removed == other.removed &&
         evicted == other.evicted && games_reported == other.games_reported &&
         reports_rejected == other.reports_rejected &&
         requests_rejected == other.requests_rejected;
}

// ---------------------------------------------------------------------------
// League.
// ---------------------------------------------------------------------------

League::League(std::string folder, const LeagueConfig& config,
               int64_t max_blob_bytes, int64_t journal_compact_bytes,
               FileSystem* fs, std::unique_ptr<FileLock> lock, State state)
    : folder_(std::move(folder)),
      config_(config),
      max_blob_bytes_(max_blob_bytes),
      journal_compact_bytes_(journal_compact_bytes),
      fs_(fs),
      lock_(std::move(lock)),
      state_(std::move(state)) {}

League::~League() = default;

std::string League::BlobPath(const std::string& sha256_hex) const {
  return absl::StrCat(folder_, "/", kBlobDir, "/", sha256_hex);
}

std::string League::IndexPath() const {
  return absl::StrCat(folder_, "/", kIndexName);
}

std::string League::JournalPath() const {
  return JournalPathFor(folder_, generation_);
}

std::string League::Serialize(const LeagueConfig& config, const State& state,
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
                      "\",\"version\":", kFormatVersion, "}\n");
}

std::string League::SerializeIndex() const {
  return Serialize(config_, state_, generation_);
}

absl::StatusOr<std::unique_ptr<League>> League::Open(
    const std::string& folder_in, const OpenOptions& options) {
  if (folder_in.empty()) {
    return absl::InvalidArgumentError("empty league folder path");
  }
  std::string folder = folder_in;
  while (folder.size() > 1 && folder.back() == '/') folder.pop_back();
  if (!options.use_stored_config) {
    if (absl::Status s = options.config.Validate(); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("league config: ", s.message()));
    }
  }
  if (options.max_blob_bytes < 0) {
    return absl::InvalidArgumentError("max_blob_bytes must be >= 0");
  }
  if (options.journal_compact_bytes < 0) {
    return absl::InvalidArgumentError(
        "journal_compact_bytes must be >= 0 (0 = no journal)");
  }
  FileSystem* fs = options.fs != nullptr ? options.fs : PosixFileSystem();
  const std::string index_path = absl::StrCat(folder, "/", kIndexName);
  const std::string blob_dir = absl::StrCat(folder, "/", kBlobDir);

  if (!options.create_if_missing) {
    absl::StatusOr<int64_t> size = fs->FileSize(index_path);
    if (absl::IsNotFound(size.status())) {
      return absl::NotFoundError(absl::StrCat("no league in ", folder, ": ",
                                              index_path, " does not exist"));
    }
    RETURN_IF_ERROR(size.status());
  }
  RETURN_IF_ERROR(fs->CreateDir(folder));
  ASSIGN_OR_RETURN(std::unique_ptr<FileLock> lock,
                   fs->Lock(absl::StrCat(folder, "/", kLockName)));
  RETURN_IF_ERROR(fs->CreateDir(blob_dir));
  ASSIGN_OR_RETURN(std::vector<std::string> blob_names, fs->List(blob_dir));
  // Journals by generation.
  std::map<int64_t, std::string> journals;
  {
    ASSIGN_OR_RETURN(std::vector<std::string> names, fs->List(folder));
    for (const std::string& name : names) {
      if (std::optional<int64_t> g = JournalGenerationOf(name)) {
        journals.emplace(*g, name);
      }
    }
  }

  absl::StatusOr<std::string> text = fs->ReadFile(index_path);
  if (!text.ok() && !absl::IsNotFound(text.status())) return text.status();
  LeagueConfig config = options.config;
  State state;
  int64_t generation = 0;
  bool journal_exists = false;
  int64_t journal_bytes = 0;
  bool journal_restart = false;
  if (!text.ok()) {
    // A new league. Never over blobs or journals: they mean the index was
    // lost.
    size_t blobs = 0;
    for (const std::string& name : blob_names) blobs += IsSha256Hex(name);
    if (blobs > 0) {
      return absl::DataLossError(absl::StrCat(
          index_path, " is missing but ", blob_dir, " holds ", blobs,
          " blob(s); refusing to start an empty league over them"));
    }
    if (!journals.empty()) {
      return absl::DataLossError(absl::StrCat(
          index_path, " is missing but ", folder, " holds ", journals.size(),
          " journal file(s) (", journals.begin()->second,
          "...); refusing to start an empty league over them"));
    }
    if (absl::Status s = config.Validate(); !s.ok()) {  // use_stored_config
      return absl::InvalidArgumentError(
          absl::StrCat("league config: ", s.message()));
    }
    ASSIGN_OR_RETURN(state.payoff, PayoffTable::Create(config.payoff_decay));
    RETURN_IF_ERROR(
        fs->WriteFileAtomic(index_path, Serialize(config, state, generation)));
  } else {
    ASSIGN_OR_RETURN(LoadedIndex loaded, ParseIndex(*text));
    if (options.use_stored_config) {
      config = loaded.config;
    } else if (loaded.config != options.config) {
      return absl::FailedPreconditionError(absl::StrCat(
          "league config in ", index_path, " differs from the options: ",
          DescribeConfigDifference(loaded.config, options.config)));
    }
    state = std::move(loaded.state);
    generation = loaded.generation;
    // A version 1 index is upgraded by the first mutation's full write
    // before any journal follows it.
    journal_restart = loaded.version < 2;
    // Every blob must be there with its size.
    std::map<std::string, int64_t> sizes;
    for (const auto& [id, entry] : state.entries) {
      auto [it, inserted] = sizes.emplace(entry.blob_sha256, entry.blob_size);
      if (!inserted && it->second != entry.blob_size) {
        return Corrupt(absl::StrCat("entry ", id),
                       absl::StrCat("blob ", entry.blob_sha256, " has size ",
                                    entry.blob_size, " here and ", it->second,
                                    " in another entry"));
      }
      if (!inserted) continue;
      const std::string path = absl::StrCat(blob_dir, "/", entry.blob_sha256);
      absl::StatusOr<int64_t> size = fs->FileSize(path);
      if (absl::IsNotFound(size.status())) {
        return absl::DataLossError(
            absl::StrCat("blob of entry ", id, " (", entry.player_id, " v",
                         entry.policy_version, ") is missing: ", path));
      }
      RETURN_IF_ERROR(size.status());
      if (*size != entry.blob_size) {
        return absl::DataLossError(absl::StrCat(
            "blob of entry ", id, " (", entry.player_id, " v",
            entry.policy_version, ") has ", *size, " bytes, the index says ",
            entry.blob_size, ": ", path));
      }
    }
    // The reports acknowledged since the index was written.
    if (auto it = journals.find(generation); it != journals.end()) {
      const std::string path = JournalPathFor(folder, generation);
      ASSIGN_OR_RETURN(std::string journal, fs->ReadFile(path));
      ASSIGN_OR_RETURN(const size_t intact,
                       ReplayJournal(config, path, journal, state));
      journal_exists = true;
      journal_bytes = static_cast<int64_t>(intact);
      if (intact < journal.size()) {
        // A torn, unacknowledged write: cut it off. If that fails, never
        // append after it: the next mutation starts a new generation.
        if (!fs->Truncate(path, journal_bytes).ok()) journal_restart = true;
      }
    }
  }

  // Leftovers of interrupted writes, orphans of dropped entries, journals of
  // other generations (a crash between an index write and the deletion of
  // the old journal). Failures here are harmless (the next Open tries
  // again; generations are never reused).
  int64_t max_generation = generation;
  for (const auto& [g, name] : journals) {
    max_generation = std::max(max_generation, g);
    if (g != generation) {
      fs->Delete(absl::StrCat(folder, "/", name)).IgnoreError();
    }
  }
  std::set<std::string> referenced;
  for (const auto& [id, entry] : state.entries) {
    referenced.insert(entry.blob_sha256);
  }
  for (const std::string& name : blob_names) {
    if (EndsWith(name, kTempSuffix) ||
        (IsSha256Hex(name) && referenced.count(name) == 0)) {
      fs->Delete(absl::StrCat(blob_dir, "/", name)).IgnoreError();
    }
  }
  fs->Delete(index_path + kTempSuffix).IgnoreError();

  std::unique_ptr<League> league(new League(
      std::move(folder), config, options.max_blob_bytes,
      options.journal_compact_bytes, fs, std::move(lock), std::move(state)));
  league->generation_ = generation;
  league->next_generation_ = max_generation + 1;
  league->journal_exists_ = journal_exists;
  league->journal_bytes_ = journal_bytes;
  league->journal_restart_ = journal_restart;
  return league;
}

absl::StatusOr<League::LoadedIndex> League::ParseIndex(
    const std::string& text) {
  // The accessors check types before every get<>(), so nothing below should
  // throw; the catch is a last line of defence against a corrupt file.
  try {
    return ParseIndexJson(text);
  } catch (const Json::exception& e) {
    return absl::DataLossError(
        absl::StrCat(kIndexName, " is corrupt: ", e.what()));
  }
}

absl::StatusOr<League::LoadedIndex> League::ParseIndexJson(
    const std::string& text) {
  Json index;
  try {
    index = Json::parse(text);
  } catch (const Json::exception& e) {  // parse_error, out_of_range (1e999)
    return absl::DataLossError(
        absl::StrCat(kIndexName, " is not valid JSON (", text.size(),
                     " bytes; truncated or corrupt): ", e.what()));
  }
  ASSIGN_OR_RETURN(std::string format, GetString(index, "format", "top"));
  if (format != kFormat) {
    return Corrupt("top.format", absl::StrCat("expected \"", kFormat,
                                              "\", got \"", format, "\""));
  }
  ASSIGN_OR_RETURN(int64_t version, GetInt(index, "version", "top", 0));
  if (version != 1 && version != kFormatVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat(kIndexName, " has format version ", version,
                     "; this build reads versions 1 and ", kFormatVersion));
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
  State state;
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
    ASSIGN_OR_RETURN(Entry entry, ParseEntry((*entries)[i], where));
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

bool League::BlobReferenced(const State& state, const std::string& sha) {
  for (const auto& [id, entry] : state.entries) {
    if (entry.blob_sha256 == sha) return true;
  }
  return false;
}

absl::Status League::WriteIndex(const State& state) {
  // Never reused, also when this write fails (it may have reached the disk).
  const int64_t generation = next_generation_++;
  // The old journal is never appended to again: after the rename the new
  // index supersedes it, and after a failure the next write starts over.
  journal_.reset();
  if (absl::Status status = fs_->WriteFileAtomic(
          IndexPath(), Serialize(config_, state, generation));
      !status.ok()) {
    journal_restart_ = true;
    return status;
  }
  const std::string old_journal = JournalPath();
  const bool had_journal = journal_exists_;
  generation_ = generation;
  journal_exists_ = false;
  journal_bytes_ = 0;
  journal_restart_ = false;
  // Its reports are in the new index; an orphan left by a failure here is
  // deleted by the next Open.
  if (had_journal) fs_->Delete(old_journal).IgnoreError();
  return absl::OkStatus();
}

absl::Status League::Commit(State next, const std::vector<Entry>& dropped) {
  RETURN_IF_ERROR(WriteIndex(next));
  state_ = std::move(next);
  std::set<std::string> deleted;
  for (const Entry& entry : dropped) {
    if (BlobReferenced(state_, entry.blob_sha256) ||
        !deleted.insert(entry.blob_sha256).second) {
      continue;
    }
    // An orphan left by a failure here is deleted by the next Open.
    fs_->Delete(BlobPath(entry.blob_sha256)).IgnoreError();
  }
  return absl::OkStatus();
}

absl::Status League::Compact() { return WriteIndex(state_); }

absl::Status League::AppendToJournal(std::string_view record) {
  LUXRL_CHECK(!journal_restart_);
  absl::Status status;
  if (journal_ == nullptr) {
    const std::string path = JournalPath();
    const bool existed = journal_exists_;
    journal_exists_ = true;  // possibly, also if the creation fails
    absl::StatusOr<std::unique_ptr<AppendFile>> file =
        existed ? fs_->OpenAppendFile(path) : fs_->NewAppendFile(path);
    if (file.ok()) {
      journal_ = *std::move(file);
    } else {
      status = file.status();
    }
  }
  if (status.ok()) status = journal_->Append(record);
  if (status.ok()) status = journal_->Sync();
  if (!status.ok()) {
    // The file may end in a partial record: never append after it.
    journal_.reset();
    journal_restart_ = true;
    return status;
  }
  journal_bytes_ += static_cast<int64_t>(record.size());
  return absl::OkStatus();
}

absl::StatusOr<size_t> League::ReplayJournal(const LeagueConfig& config,
                                             const std::string& path,
                                             std::string_view text,
                                             State& state) {
  const std::string_view magic = kRecordMagicBytes;
  size_t pos = 0;
  while (pos < text.size()) {
    std::string_view payload;
    size_t end = 0;
    if (!IntactRecordAt(text, pos, &payload, &end)) {
      // Torn (the last write, never acknowledged) unless an intact record
      // follows.
      for (size_t later = text.find(magic, pos + 1);
           later != std::string_view::npos;
           later = text.find(magic, later + 1)) {
        std::string_view unused_payload;
        size_t unused_end = 0;
        if (IntactRecordAt(text, later, &unused_payload, &unused_end)) {
          return absl::DataLossError(absl::StrCat(
              path, " at offset ", pos,
              ": corrupt record (bad magic, length or CRC-32) followed by an "
              "intact record at offset ",
              later));
        }
      }
      return pos;
    }
    auto fail = [&](std::string_view what) {
      return absl::DataLossError(
          absl::StrCat(path, " at offset ", pos, ": ", Sv(what)));
    };
    absl::StatusOr<DecodedRecord> record = DecodeRecord(payload);
    if (!record.ok()) return fail(std::string(record.status().message()));
    if (record->reports_rejected < state.counters.reports_rejected ||
        record->requests_rejected < state.counters.requests_rejected) {
      return fail(absl::StrCat(
          "rejection counters go backwards (reports_rejected ",
          state.counters.reports_rejected, " -> ", record->reports_rejected,
          ", requests_rejected ", state.counters.requests_rejected, " -> ",
          record->requests_rejected, ")"));
    }
    Overlay overlay;
    for (size_t i = 0; i < record->reports.size(); ++i) {
      const Report& report = record->reports[i];
      if (absl::Status s = RateReport(config, state.entries, overlay, report);
          !s.ok()) {
        return fail(absl::StrCat("report ", i, " (", report.a, " ",
                                 Sv(OutcomeName(report.outcome)), " against ",
                                 report.b, ") does not replay: ", s.message()));
      }
    }
    LeagueCounters counters = state.counters;
    counters.reports_rejected = record->reports_rejected;
    counters.requests_rejected = record->requests_rejected;
    ApplyRated(overlay, record->reports, counters, state);
    pos = end;
  }
  return pos;
}

absl::StatusOr<int64_t> League::AddEntry(const CheckpointInfo& info,
                                         std::string_view blob,
                                         const Rating& rating, bool anchor) {
  RETURN_IF_ERROR(ValidateInfo(info));
  RETURN_IF_ERROR(
      ValidateRating(rating, anchor ? "anchor rating" : "initial rating"));
  if (static_cast<int64_t>(blob.size()) > max_blob_bytes_) {
    return absl::InvalidArgumentError(absl::StrCat(
        "blob has ", blob.size(), " bytes; the limit is ", max_blob_bytes_));
  }
  const std::string sha = Sha256Hex(blob);
  for (const auto& [id, entry] : state_.entries) {
    if (entry.player_id != info.player_id ||
        entry.policy_version != info.policy_version) {
      continue;
    }
    const bool same = entry.env_steps == info.env_steps &&
                      entry.config_hash == info.config_hash &&
                      entry.blob_sha256 == sha && entry.anchor == anchor &&
                      (!anchor || (entry.rating.mu == rating.mu &&
                                   entry.rating.sigma == rating.sigma));
    if (same) return id;  // an exact retry
    return absl::AlreadyExistsError(absl::StrCat(
        "entry ", id, " already holds player \"", info.player_id, "\" version ",
        info.policy_version, " with other metadata or blob"));
  }

  State next = state_;
  std::vector<Entry> dropped;
  if (!anchor && config_.pool_limit > 0) {
    while (true) {
      int64_t non_anchors = 0;
      const Entry* victim = nullptr;
      for (const auto& [id, entry] : next.entries) {
        if (entry.anchor) continue;
        ++non_anchors;
        if (victim == nullptr) {
          victim = &entry;
          continue;
        }
        if (config_.eviction == Eviction::kFifo) {
          if (Older(entry, *victim)) victim = &entry;
        } else {
          const double e = Expose(config_.trueskill, entry.rating);
          const double v = Expose(config_.trueskill, victim->rating);
          if (e < v || (e == v && Older(entry, *victim))) victim = &entry;
        }
      }
      if (non_anchors < config_.pool_limit || victim == nullptr) break;
      const int64_t victim_id = victim->id;
      dropped.push_back(*victim);
      next.entries.erase(victim_id);
      next.payoff.Remove(victim_id);
      ++next.counters.evicted;
    }
  }

  Entry entry;
  entry.id = next.next_id++;
  entry.player_id = info.player_id;
  entry.policy_version = info.policy_version;
  entry.env_steps = info.env_steps;
  entry.config_hash = info.config_hash;
  entry.blob_sha256 = sha;
  entry.blob_size = static_cast<int64_t>(blob.size());
  entry.created_order = entry.id;
  entry.rating = rating;
  entry.anchor = anchor;
  const int64_t id = entry.id;
  next.entries.emplace(id, std::move(entry));
  ++(anchor ? next.counters.anchors_added : next.counters.registered);

  // The blob first: an index never names a blob that is not on disk. A
  // referenced blob is on disk already (Open checked it, or we wrote it).
  if (!BlobReferenced(state_, sha)) {
    RETURN_IF_ERROR(fs_->WriteFileAtomic(BlobPath(sha), blob));
  }
  RETURN_IF_ERROR(Commit(std::move(next), dropped));
  return id;
}

absl::StatusOr<int64_t> League::Register(const CheckpointInfo& info,
                                         std::string_view blob,
                                         std::optional<Rating> initial_rating) {
  return AddEntry(info, blob,
                  initial_rating.value_or(config_.trueskill.NewRating()),
                  /*anchor=*/false);
}

absl::StatusOr<int64_t> League::AddAnchor(const CheckpointInfo& info,
                                          std::string_view blob,
                                          const Rating& rating) {
  return AddEntry(info, blob, rating, /*anchor=*/true);
}

absl::Status League::Remove(int64_t id) {
  auto it = state_.entries.find(id);
  if (it == state_.entries.end()) {
    return absl::NotFoundError(absl::StrCat("no pool entry with id ", id));
  }
  std::vector<Entry> dropped = {it->second};
  State next = state_;
  next.entries.erase(id);
  next.payoff.Remove(id);
  ++next.counters.removed;
  return Commit(std::move(next), dropped);
}

absl::Status League::RateReport(const LeagueConfig& config,
                                const std::map<int64_t, Entry>& entries,
                                Overlay& overlay, const Report& report) {
  if (report.a == report.b) {
    return absl::InvalidArgumentError(
        absl::StrCat("report of entry ", report.a, " against itself"));
  }
  // The entries as the batch left them so far.
  auto lookup = [&](int64_t id) -> std::optional<RatedEntry> {
    if (auto it = overlay.find(id); it != overlay.end()) return it->second;
    auto it = entries.find(id);
    if (it == entries.end()) return std::nullopt;
    return RatedEntry{it->second.rating, it->second.games, it->second.anchor};
  };
  std::optional<RatedEntry> ea = lookup(report.a);
  std::optional<RatedEntry> eb = lookup(report.b);
  for (const auto& [entry, id] :
       {std::pair{&ea, report.a}, std::pair{&eb, report.b}}) {
    if (!entry->has_value()) {
      return absl::NotFoundError(absl::StrCat("no pool entry with id ", id));
    }
  }
  if (!(ea->anchor && eb->anchor)) {
    const bool a_first = report.outcome != Outcome::kLoss;
    absl::StatusOr<std::pair<Rating, Rating>> rated = Rate1vs1(
        config.trueskill, a_first ? ea->rating : eb->rating,
        a_first ? eb->rating : ea->rating, report.outcome == Outcome::kDraw);
    if (!rated.ok()) {
      return absl::Status(
          rated.status().code(),
          absl::StrCat("rating entry ", report.a, " ",
                       Sv(OutcomeName(report.outcome)), " against entry ",
                       report.b, ": ", rated.status().message()));
    }
    const Rating& new_a = a_first ? rated->first : rated->second;
    const Rating& new_b = a_first ? rated->second : rated->first;
    if (!ea->anchor) ea->rating = new_a;
    if (!eb->anchor) eb->rating = new_b;
  }
  ++ea->games;
  ++eb->games;
  overlay[report.a] = *ea;
  overlay[report.b] = *eb;
  return absl::OkStatus();
}

void League::ApplyRated(const Overlay& overlay,
                        const std::vector<Report>& accepted,
                        const LeagueCounters& counters, State& state) {
  for (const auto& [id, rated] : overlay) {
    auto it = state.entries.find(id);
    LUXRL_CHECK(it != state.entries.end());
    it->second.rating = rated.rating;
    it->second.games = rated.games;
  }
  for (const Report& report : accepted) {
    // Only a self pair fails, and RateReport rejected those.
    const absl::Status status =
        state.payoff.Update(report.a, report.b, report.outcome);
    LUXRL_CHECK(status.ok());
  }
  state.counters.games_reported += static_cast<int64_t>(accepted.size());
  state.counters.reports_rejected = counters.reports_rejected;
  state.counters.requests_rejected = counters.requests_rejected;
}

absl::StatusOr<std::vector<absl::Status>> League::ReportResults(
    const std::vector<Report>& reports) {
  // Rate the batch without touching the state.
  Overlay overlay;
  std::vector<Report> accepted;
  std::vector<absl::Status> statuses;
  statuses.reserve(reports.size());
  LeagueCounters counters = state_.counters;
  for (const Report& report : reports) {
    absl::Status status = RateReport(config_, state_.entries, overlay, report);
    if (status.ok()) {
      accepted.push_back(report);
    } else {
      ++counters.reports_rejected;
    }
    statuses.push_back(std::move(status));
  }
  if (accepted.empty()) {
    // Nothing to store: only the rejection counter moves (in memory).
    state_.counters.reports_rejected = counters.reports_rejected;
    return statuses;
  }
  if (journal_compact_bytes_ == 0 || journal_restart_ ||
      RecordPayloadBytes(accepted.size()) > kMaxRecordPayloadBytes) {
    // A full write.
    State next = state_;
    ApplyRated(overlay, accepted, counters, next);
    RETURN_IF_ERROR(Commit(std::move(next), {}));
    return statuses;
  }
  RETURN_IF_ERROR(AppendToJournal(EncodeRecord(accepted, counters)));
  ApplyRated(overlay, accepted, counters, state_);
  if (journal_bytes_ >= journal_compact_bytes_) {
    // The batch is durable in the journal whatever happens here; a failure
    // only means that the next mutation does a full write.
    WriteIndex(state_).IgnoreError();
  }
  return statuses;
}

absl::Status League::ReportResult(const Report& report) {
  ASSIGN_OR_RETURN(std::vector<absl::Status> statuses, ReportResults({report}));
  return statuses[0];
}

absl::StatusOr<Entry> League::Get(int64_t id) const {
  auto it = state_.entries.find(id);
  if (it == state_.entries.end()) {
    return absl::NotFoundError(absl::StrCat("no pool entry with id ", id));
  }
  return it->second;
}

absl::StatusOr<std::string> League::ReadBlob(int64_t id) const {
  ASSIGN_OR_RETURN(Entry entry, Get(id));
  const std::string path = BlobPath(entry.blob_sha256);
  absl::StatusOr<std::string> data = fs_->ReadFile(path);
  if (absl::IsNotFound(data.status())) {
    return absl::DataLossError(
        absl::StrCat("blob of entry ", id, " is missing: ", path));
  }
  RETURN_IF_ERROR(data.status());
  if (static_cast<int64_t>(data->size()) != entry.blob_size) {
    return absl::DataLossError(
        absl::StrCat("blob of entry ", id, " has ", data->size(),
                     " bytes, the index says ", entry.blob_size, ": ", path));
  }
  if (Sha256Hex(*data) != entry.blob_sha256) {
    return absl::DataLossError(absl::StrCat(
        "blob of entry ", id, " does not match its SHA-256: ", path));
  }
  return data;
}

absl::Status League::VerifyBlobs() const {
  std::set<std::string> checked;
  for (const auto& [id, entry] : state_.entries) {
    if (!checked.insert(entry.blob_sha256).second) continue;
    RETURN_IF_ERROR(ReadBlob(id).status());
  }
  return absl::OkStatus();
}

std::vector<Entry> League::List() const {
  std::vector<Entry> entries;
  entries.reserve(state_.entries.size());
  for (const auto& [id, entry] : state_.entries) entries.push_back(entry);
  return entries;
}

std::vector<Entry> League::Leaderboard() const {
  std::vector<Entry> entries = List();
  std::stable_sort(entries.begin(), entries.end(),
                   [this](const Entry& x, const Entry& y) {
                     return Expose(config_.trueskill, x.rating) >
                            Expose(config_.trueskill, y.rating);
                   });
  return entries;
}

size_t League::num_anchors() const {
  size_t n = 0;
  for (const auto& [id, entry] : state_.entries) n += entry.anchor ? 1 : 0;
  return n;
}

std::vector<PoolEntry> League::Candidates(bool include_anchors) const {
  std::vector<PoolEntry> candidates;
  candidates.reserve(state_.entries.size());
  for (const auto& [id, entry] : state_.entries) {
    if (entry.anchor && !include_anchors) continue;
    candidates.push_back(PoolEntry{entry.id, entry.policy_version,
                                   entry.created_order, entry.rating,
                                   entry.anchor});
  }
  return candidates;
}

absl::StatusOr<SampledOpponent> League::SampleOpponent(
    const SamplerConfig& config, const Requester& requester,
    std::mt19937_64& rng, bool include_anchors) const {
  const std::vector<PoolEntry> candidates = Candidates(include_anchors);
  ASSIGN_OR_RETURN(
      SampleResult result,
      ::luxrl::league::SampleOpponent(config, candidates, requester,
                                      state_.payoff, config_.trueskill, rng));
  return SampledOpponent{state_.entries.at(result.id), result.component};
}

absl::StatusOr<SampledOpponent> League::SampleOpponentFor(
    const SamplerConfig& config, int64_t requester_id, std::mt19937_64& rng,
    bool include_anchors) const {
  ASSIGN_OR_RETURN(Entry requester, Get(requester_id));
  return SampleOpponent(config, Requester{requester.id, requester.rating}, rng,
                        include_anchors);
}

}  // namespace luxrl::league
