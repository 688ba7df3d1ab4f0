// The league's checkpoint pool: every registered checkpoint (an opaque blob
// plus metadata), its TrueSkill rating, the payoff table between entries and
// the league's counters, all kept durably under one folder. The server
// (league_server) and in-process users (the learner) drive it; it never
// looks inside a blob.
//
// Folder layout:
//   <folder>/index.json   the whole state except blob bytes (format below)
//   <folder>/blobs/<h>    blob with SHA-256 h (64 lower-case hex digits);
//                         identical content is stored once
//   <folder>/LOCK         flock()ed while a League has the folder open, so a
//                         second League (process or object) gets an error
//
// Durability: every mutation (Register, AddAnchor, Remove, ReportResult(s))
// builds the new state on a copy, writes the blob first if there is one
// (`blobs/<h>.tmp`, fsync, rename, fsync the folder), then rewrites the whole
// index the same way (`index.json.tmp`, fsync, rename over `index.json`,
// fsync `<folder>`), and only then makes the copy the live state and returns
// OK. So an OK return ("acknowledged") survives a kill -9 or power loss at
// any later moment, and a failed mutation leaves the in-memory state as it
// was. Blobs no longer referenced are deleted after the index write; a crash
// or failure in between leaves an orphan blob that the next Open() deletes,
// together with leftover `*.tmp` files.
//
// Failure modes of the write: if it fails before the rename, index.json keeps
// the old state (memory == disk). If only the final folder fsync fails, the
// new index may or may not survive a crash while memory keeps the old state;
// the next acknowledged mutation rewrites the index in full, so disk and
// memory converge. Clients should treat an IO error as "outcome unknown"
// (Register is idempotent for an exact retry, see there).
//
// Cost: each mutation copies the state and rewrites the whole index. For a
// pool of 100 entries whose 4950 pairs have all played (a 130 KB index) one
// report takes about 1.3 ms on an ext4 VM disk (0.5 ms serializing, 0.1 ms
// copying, the rest fsync), and a ReportResults batch of 64 about the same:
// a server that wants sub-millisecond reports should group concurrent
// reports into one ReportResults call (group commit).
//
// index.json (one line of compact JSON, keys sorted in the file; listed
// here in a readable order):
//   {"body": BODY, "body_crc32": "8 hex digits", "format":
//    "luxrl-league-index", "version": 1}
// where body_crc32 is zlib's CRC-32 of BODY's bytes exactly as they stand in
// the file (the writer always emits this layout, keys sorted, no spaces).
//   BODY = {
//     "config": {"pool_limit": int, "eviction": "fifo"|"lowest_rating",
//                "payoff_decay": double,
//                "trueskill": {"mu","sigma","beta","tau","draw_probability"}},
//     "next_id": int,
//     "counters": {"registered", "anchors_added", "removed", "evicted",
//                  "games_reported", "reports_rejected", "requests_rejected"},
//     "entries": [{"id", "player_id", "policy_version", "env_steps",
//                  "config_hash", "blob_sha256", "blob_size",
//                  "created_order", "mu", "sigma", "games", "anchor"}, ...]
//                (ascending id),
//     "payoff": {"decay": double, "rows": [[a, b, wins, draws, losses], ...]}
//   }
// Doubles are written in the shortest form that reads back to the same
// double, so a reopened league has bit-identical ratings and payoff counts.
// Open() checks everything: the JSON syntax, the checksum, the format and
// version, every field's type and range, the references between entries and
// payoff rows, and that every entry's blob exists with its size. Any failure
// is a clear DataLoss (FailedPrecondition for a newer format version or a
// config mismatch), never a crash. Blob contents are verified on every
// ReadBlob() and by VerifyBlobs().
//
// Ids: an entry's id is assigned at registration from `next_id` (0, 1, 2,
// ...), never reused, also after eviction or a restart. The id is the
// player id of the PayoffTable and of the sampler (PoolEntry::id); the
// string `player_id` of an entry names the agent (lineage) that produced the
// checkpoint, e.g. "main".
//
// Thread-safety: League is not thread-safe. The server serializes all calls
// (one thread, or a mutex around every call; const calls may run concurrently
// with each other, never with a mutation). The POSIX FileSystem is stateless
// and thread-safe.
#ifndef LUXRL_LEAGUE_POOL_H_
#define LUXRL_LEAGUE_POOL_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/payoff.h"
#include "league/sampling.h"
#include "league/trueskill.h"

namespace luxrl::league {

// ---------------------------------------------------------------------------
// File system (leveldb-style Env), injectable for tests.
// ---------------------------------------------------------------------------

// Held lock; releases it when destroyed.
class FileLock {
 public:
  virtual ~FileLock() = default;
};

// The few operations the league needs. Paths are plain strings ('/'
// separated). Error codes: NotFound for a missing file or folder,
// FailedPrecondition for a lock held elsewhere, otherwise what errno maps to
// (absl::ErrnoToStatus), with the path and operation in the message.
class FileSystem {
 public:
  virtual ~FileSystem() = default;

  // Creates the folder and missing parents; OK if it already exists.
  virtual absl::Status CreateDir(const std::string& path) = 0;
  // Replaces `path` by `data` atomically: writes `path + ".tmp"`, fsyncs it,
  // renames it over `path`, fsyncs the containing folder. On an error before
  // the rename, `path` is untouched (the temp file is removed if possible).
  virtual absl::Status WriteFileAtomic(const std::string& path,
                                       std::string_view data) = 0;
  virtual absl::StatusOr<std::string> ReadFile(const std::string& path) = 0;
  // Size in bytes of a regular file.
  virtual absl::StatusOr<int64_t> FileSize(const std::string& path) = 0;
  virtual absl::Status Delete(const std::string& path) = 0;
  // Names (not paths) of the folder's entries, without "." and "..",
  // sorted.
  virtual absl::StatusOr<std::vector<std::string>> List(
      const std::string& dir) = 0;
  // Exclusive advisory lock on `path` (created if missing), not waiting:
  // FailedPrecondition if it is held by another FileLock.
  virtual absl::StatusOr<std::unique_ptr<FileLock>> Lock(
      const std::string& path) = 0;
};

// The real one (open/write/fsync/rename/flock). A process-wide object that
// lives forever; thread-safe.
FileSystem* PosixFileSystem();

// ---------------------------------------------------------------------------
// Configuration and records.
// ---------------------------------------------------------------------------

enum class Eviction {
  kFifo,          // the oldest non-anchor entry (the paper's queue)
  kLowestRating,  // the lowest Expose() among non-anchors; ties: the oldest
};

// "fifo", "lowest_rating".
std::string_view EvictionName(Eviction eviction);
// The exact names above; InvalidArgument listing them otherwise.
absl::StatusOr<Eviction> ParseEviction(std::string_view name);

// Stored in the index; a league keeps it for life.
struct LeagueConfig {
  // Most non-anchor entries the pool holds (anchors come on top); 0 = no
  // limit. Registering into a full pool first evicts one entry.
  int64_t pool_limit = 0;
  Eviction eviction = Eviction::kFifo;
  TrueSkillEnv trueskill;
  double payoff_decay = PayoffTable::kDefaultDecay;

  // InvalidArgument for pool_limit < 0, an unknown eviction, a bad TrueSkill
  // env (TrueSkillEnv::Validate) or a decay outside (0, 1].
  absl::Status Validate() const;
  bool operator==(const LeagueConfig& other) const;
  bool operator!=(const LeagueConfig& other) const { return !(*this == other); }
};

struct OpenOptions {
  // The config of a new league; for an existing one it must equal the stored
  // config (FailedPrecondition naming the difference) unless
  // use_stored_config is set.
  LeagueConfig config;
  // Create the folder and an empty league when there is no index.json;
  // otherwise NotFound.
  bool create_if_missing = true;
  // Take the stored config and ignore `config` (for tools that inspect a
  // folder).
  bool use_stored_config = false;
  // Largest blob Register/AddAnchor accept (not stored).
  int64_t max_blob_bytes = int64_t{1} << 30;
  // nullptr: PosixFileSystem(). Must outlive the League.
  FileSystem* fs = nullptr;
};

// What a client says about a checkpoint when registering it. Strings are
// printable ASCII (0x20..0x7e); player_id 1..256 bytes, config_hash 0..256.
struct CheckpointInfo {
  std::string player_id;       // the agent that produced it, e.g. "main"
  int64_t policy_version = 0;  // >= 0
  int64_t env_steps = 0;       // >= 0
  std::string config_hash;     // of the training config (opaque)
};

// One pool entry (a checkpoint or an anchor).
struct Entry {
  int64_t id = 0;  // assigned, increasing, never reused
  std::string player_id;
  int64_t policy_version = 0;
  int64_t env_steps = 0;
  std::string config_hash;
  std::string blob_sha256;    // 64 lower-case hex digits
  int64_t blob_size = 0;      // bytes
  int64_t created_order = 0;  // registration order (the id at creation)
  Rating rating;
  int64_t games = 0;  // accepted reports that involved the entry
  bool anchor = false;

  bool operator==(const Entry& other) const;
  bool operator!=(const Entry& other) const { return !(*this == other); }
};

struct LeagueCounters {
  int64_t registered = 0;      // checkpoints added by Register
  int64_t anchors_added = 0;   // entries added by AddAnchor
  int64_t removed = 0;         // entries dropped by Remove
  int64_t evicted = 0;         // entries dropped by the pool limit
  int64_t games_reported = 0;  // accepted reports
  // The two below change without a mutation of their own; they are stored
  // with the next acknowledged mutation (so a restart may lose the latest).
  int64_t reports_rejected = 0;   // reports that got an error status
  int64_t requests_rejected = 0;  // counted by the caller (CountRejected...)

  bool operator==(const LeagueCounters& other) const;
};

// One game between two entries; `outcome` is from a's point of view.
struct Report {
  int64_t a = 0;
  int64_t b = 0;
  Outcome outcome = Outcome::kWin;
};

struct SampledOpponent {
  Entry entry;
  size_t component = 0;  // the mixture component that chose it
};

// ---------------------------------------------------------------------------
// The league.
// ---------------------------------------------------------------------------

class League {
 public:
  // Opens the league stored in `folder`, or creates an empty one there (see
  // OpenOptions). Validates the whole index (see the top of this file),
  // removes leftover temp files and orphan blobs, and takes the folder's
  // LOCK. Errors: InvalidArgument for bad options; NotFound without an index
  // and create_if_missing = false; DataLoss for a corrupt or inconsistent
  // index, a missing or truncated blob, or blobs without an index (an empty
  // league is never created over them); FailedPrecondition for a config
  // mismatch, a newer index version, or a folder locked by another League;
  // IO errors as the FileSystem returns them.
  static absl::StatusOr<std::unique_ptr<League>> Open(
      const std::string& folder, const OpenOptions& options);

  League(const League&) = delete;
  League& operator=(const League&) = delete;
  ~League();

  // Adds a checkpoint with `initial_rating` (default: the env's new rating)
  // and returns its id. In a full pool one non-anchor entry is evicted first
  // (never the new one): it leaves the index and the payoff table, and its
  // blob is deleted unless another entry still has the same content.
  // Idempotent retry: if an entry with the same player_id and
  // policy_version exists and everything else (env_steps, config_hash,
  // blob content, anchor flag = false) is equal, returns that entry's id and
  // changes nothing; if something differs, AlreadyExists. InvalidArgument
  // for bad info (see CheckpointInfo), a blob over max_blob_bytes, or a bad
  // initial rating (finite mu, finite sigma > 0). IO errors: nothing changed.
  absl::StatusOr<int64_t> Register(
      const CheckpointInfo& info, std::string_view blob,
      std::optional<Rating> initial_rating = std::nullopt);

  // Adds an anchor: an entry with the fixed `rating` that is never evicted
  // and never re-rated (ReportResult only updates its opponent). The blob
  // may be empty (e.g. a scripted bot). Same validation and idempotent retry
  // rule as Register (the rating must match too).
  absl::StatusOr<int64_t> AddAnchor(const CheckpointInfo& info,
                                    std::string_view blob,
                                    const Rating& rating);

  // Drops an entry (also an anchor) like an eviction. NotFound for an
  // unknown id.
  absl::Status Remove(int64_t id);

  // Records one game: TrueSkill (Rate1vs1 with the league's env; a draw is
  // rated as drawn) for the non-anchor side(s), the payoff table (also for
  // anchors) and both entries' games. Errors, with nothing changed except
  // reports_rejected in memory: NotFound for an unknown id, InvalidArgument
  // for a == b, Rate1vs1's errors (e.g. OutOfRange for an extreme rating
  // gap). IO errors: nothing changed.
  absl::Status ReportResult(const Report& report);
  absl::Status ReportResult(int64_t a, int64_t b, Outcome outcome) {
    return ReportResult(Report{a, b, outcome});
  }

  // Applies reports in order (each sees the ratings the earlier ones left)
  // with one index write for the whole batch, and returns one status per
  // report (the errors of ReportResult; a rejected report changes nothing).
  // The returned status is an IO error if the write failed; then none of the
  // batch is applied.
  absl::StatusOr<std::vector<absl::Status>> ReportResults(
      const std::vector<Report>& reports);

  // Counts a request the caller rejected (requests_rejected; in memory,
  // stored with the next mutation).
  void CountRejectedRequest() { ++state_.counters.requests_rejected; }

  // --- Lookups (no IO unless noted). ---

  // NotFound for an unknown id.
  absl::StatusOr<Entry> Get(int64_t id) const;
  // Reads the entry's blob and checks its size and SHA-256: NotFound for an
  // unknown id, DataLoss when the file is missing or its content does not
  // match.
  absl::StatusOr<std::string> ReadBlob(int64_t id) const;
  // Reads every referenced blob and checks it; the first DataLoss found.
  absl::Status VerifyBlobs() const;
  // All entries, ascending id.
  std::vector<Entry> List() const;
  // All entries by Expose() descending; ties: smaller id first.
  std::vector<Entry> Leaderboard() const;
  size_t size() const { return state_.entries.size(); }
  size_t num_anchors() const;

  // The entries as sampler candidates, ascending id (anchors optional).
  std::vector<PoolEntry> Candidates(bool include_anchors = true) const;
  // Draws an opponent for `requester` with SampleOpponent over Candidates()
  // and the league's payoff table and env; its errors (e.g. InvalidArgument
  // for an empty pool or a bad config).
  absl::StatusOr<SampledOpponent> SampleOpponent(
      const SamplerConfig& config, const Requester& requester,
      std::mt19937_64& rng, bool include_anchors = true) const;
  // The same for a requester that is a pool entry (its id and rating);
  // NotFound for an unknown id.
  absl::StatusOr<SampledOpponent> SampleOpponentFor(
      const SamplerConfig& config, int64_t requester_id, std::mt19937_64& rng,
      bool include_anchors = true) const;

  const PayoffTable& payoff() const { return state_.payoff; }
  const LeagueCounters& counters() const { return state_.counters; }
  const LeagueConfig& config() const { return config_; }
  // The id the next new entry gets.
  int64_t next_id() const { return state_.next_id; }
  const std::string& folder() const { return folder_; }
  std::string BlobPath(const std::string& sha256_hex) const;
  std::string IndexPath() const;

  // The exact bytes index.json holds for the current state (tests compare
  // leagues with it).
  std::string SerializeIndex() const;

 private:
  struct State {
    std::map<int64_t, Entry> entries;  // by id
    PayoffTable payoff;
    LeagueCounters counters;
    int64_t next_id = 0;
  };

  League(std::string folder, const LeagueConfig& config, int64_t max_blob_bytes,
         FileSystem* fs, std::unique_ptr<FileLock> lock, State state);

  static std::string Serialize(const LeagueConfig& config, const State& state);
  // Parses and validates index.json (all but the blob files).
  static absl::StatusOr<std::pair<LeagueConfig, State>> ParseIndex(
      const std::string& text);
  static absl::StatusOr<std::pair<LeagueConfig, State>> ParseIndexJson(
      const std::string& text);
  // Applies one report to `state`; on error `state` is unchanged.
  static absl::Status ApplyReport(const LeagueConfig& config, State& state,
                                  const Report& report);
  static bool BlobReferenced(const State& state, const std::string& sha);
  absl::StatusOr<int64_t> AddEntry(const CheckpointInfo& info,
                                   std::string_view blob, const Rating& rating,
                                   bool anchor);
  // Writes `next` as the index, then makes it the live state and deletes the
  // blobs that only entries in `dropped` referenced.
  absl::Status Commit(State next, const std::vector<Entry>& dropped);

  std::string folder_;
  LeagueConfig config_;
  int64_t max_blob_bytes_;
  FileSystem* fs_;
  std::unique_ptr<FileLock> lock_;
  State state_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_POOL_H_
