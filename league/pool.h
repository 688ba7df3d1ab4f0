// The league's checkpoint pool: every registered checkpoint (an opaque blob
// plus metadata), its TrueSkill rating, the payoff table between entries and
// the league's counters, all kept durably under one folder. The server
// (league_server) and in-process users (the learner) drive it; it never
// looks inside a blob.
//
// Folder layout:
//   <folder>/index.json   the state as of the start of the current journal
//                         generation G (format below)
//   <folder>/journal.<G>  the reports acknowledged since (decimal G; created
//                         on the first report of the generation)
//   <folder>/blobs/<h>    blob with SHA-256 h (64 lower-case hex digits);
//                         identical content is stored once
//   <folder>/LOCK         flock()ed while a League has the folder open, so a
//                         second League (process or object) gets an error
//
// Durability: every mutation builds its result without touching the live
// state and makes it live only once it is durable, then returns OK. So an OK
// return ("acknowledged") survives a kill -9 or power loss at any later
// moment, and a failed mutation leaves the in-memory state as it was. There
// are two ways to make a mutation durable:
//
// * Full write (Register, AddAnchor, Remove, Compact, and reports in the
//   cases below): the blob first if there is one (`blobs/<h>.tmp`, fsync,
//   rename, fsync the folder), then the whole index the same way
//   (`index.json.tmp`, fsync, rename over `index.json`, fsync `<folder>`),
//   stamped with a new journal generation G' > G; after the rename
//   journal.<G> is deleted (its reports are in the new index). Blobs no
//   longer referenced are deleted after the index write; a crash or failure
//   in between leaves an orphan blob or journal that the next Open()
//   deletes, together with leftover `*.tmp` files.
// * Journal append (ReportResult, ReportResults): ONE record for the whole
//   batch (format below) is appended to journal.<G> and fdatasync()ed; a new
//   journal file is created with O_TRUNC and the folder fsynced before its
//   first record. Open() reads index.json (generation G) and replays
//   journal.<G> record by record with the same code the live league ran, so
//   ratings and payoff come back bit-identical. When the journal reaches
//   OpenOptions::journal_compact_bytes, the report that crossed the limit
//   does a full write after its record is durable (compaction; its failure
//   does not fail the report, whose record is durable). Reports do a full
//   write instead of an append when journal_compact_bytes is 0, when the
//   journal needs a restart (below), or for a batch whose record would
//   exceed 16 MiB.
//
// Failure modes: if a full write fails before the rename, index.json keeps
// the old state (memory == disk). If only the final folder fsync fails, the
// new index may or may not survive a crash while memory keeps the old state.
// If an append or its fdatasync fails, the journal may end in a partial (or
// complete but unacknowledged) record. In every one of these cases the
// journal needs a restart: the League never appends to that file again, the
// next mutation (also a report) does a full write with a generation never
// used before, so disk and memory converge. Clients should treat an IO error
// as "outcome unknown" (a crash before the next mutation may keep the failed
// batch; Register is idempotent for an exact retry, see there).
//
// Torn records: Open() treats a record that is cut short or has a wrong
// magic, length or CRC as a torn (never acknowledged) write if no intact
// record starts anywhere after it, and truncates the journal there (if the
// truncate fails the journal needs a restart). A bad record followed by an
// intact one, or an intact record that does not replay (unknown id, rating
// error, counters going backwards, bad layout), is DataLoss naming the journal
// file and the record's offset. (Damage inside the last record on its own looks
// like a torn write and drops that record.)
//
// Cost (100 entries whose 4950 pairs have all played, a 127 KB index, ext4
// VM disk, 2,000 reports at random pairs): a journaled report is one append
// of a 49-byte record (+17 bytes per extra report of a batch) plus
// fdatasync, p50 0.2 ms, p99 0.3-0.8 ms (the disk's fdatasync; the CPU part
// is about 5 us: no copy of the state, no serializing); a batch of 8 costs
// about the same (p50 0.22-0.27 ms, p99 0.4-1 ms). A full write (Register,
// Remove, Compact, compaction, journal_compact_bytes = 0) costs about 1.3 ms
// on an idle disk (0.5 ms serializing, 0.1 ms copying, the rest fsync) and
// 2-2.6 ms p50 measured alongside the figures above on a busy machine. With
// the default 1 MiB threshold a compaction comes every ~21,000 single
// reports, and Open() replays such a full journal in about 60 ms. A server
// should still group concurrent reports into one ReportResults call (group
// commit): one fdatasync for the group.
//
// index.json (one line of compact JSON, keys sorted in the file; listed
// here in a readable order):
//   {"body": BODY, "body_crc32": "8 hex digits", "format":
//    "luxrl-league-index", "version": 2}
// where body_crc32 is zlib's CRC-32 of BODY's bytes exactly as they stand in
// the file (the writer always emits this layout, keys sorted, no spaces).
//   BODY = {
//     "config": {"pool_limit": int, "eviction": "fifo"|"lowest_rating",
//                "payoff_decay": double,
//                "trueskill": {"mu","sigma","beta","tau","draw_probability"}},
//     "journal_generation": int (>= 0; version 2 only),
//     "next_id": int,
//     "counters": {"registered", "anchors_added", "removed", "evicted",
//                  "games_reported", "reports_rejected", "requests_rejected"},
//     "entries": [{"id", "player_id", "policy_version", "env_steps",
//                  "config_hash", "blob_sha256", "blob_size",
//                  "created_order", "mu", "sigma", "games", "anchor"}, ...]
//                (ascending id),
//     "payoff": {"decay": double, "rows": [[a, b, wins, draws, losses], ...]}
//   }
// Versions: this build writes version 2 and reads versions 1 and 2. A
// version 1 index (written before the journal existed) has no
// "journal_generation" (DataLoss if it has one) and opens as generation 0;
// the first mutation then does a full write, so a version 1 index is never
// followed by a journal (an older build refuses a version 2 index instead
// of silently ignoring its journal). Version 2 requires the field.
// Doubles are written in the shortest form that reads back to the same
// double, so a reopened league has bit-identical ratings and payoff counts.
// Open() checks everything: the JSON syntax, the checksum, the format and
// version, every field's type and range, the references between entries and
// payoff rows, the journal (above), and that every entry's blob exists with
// its size. Any failure is a clear DataLoss (FailedPrecondition for a newer
// format version or a config mismatch), never a crash. Blob contents are
// verified on every ReadBlob() and by VerifyBlobs().
//
// journal.<G>: a sequence of records, all integers little-endian:
//   u32 magic 0x314a584c (the bytes "LXJ1")
//   u32 n, the payload's length in bytes (n <= 16 MiB)
//   u32 zlib CRC-32 of the 4 bytes of n followed by the payload
//   payload (n bytes):
//     u64 reports_rejected, u64 requests_rejected (the counters after the
//         batch, so rejections persist too)
//     u32 count >= 1 (n == 20 + 17 * count)
//     count x {i64 a, i64 b, u8 outcome (0 win, 1 draw, 2 loss)}: the
//         batch's accepted reports in order (rejected ones are not
//         journaled; a batch without accepted reports writes nothing).
//
// SerializeIndex() and generations: SerializeIndex() is the index of the
// current state (journal folded in) stamped with the current generation G,
// i.e. exactly what index.json holds whenever the journal is empty (after a
// full write or Compact()), and a league reopened from index + journal
// serializes to the same bytes as the live one did. Two leagues with the same
// history of mutations have the same generation; the generation of a league
// whose writes failed or that compacted at other moments may differ while
// the rest of the bytes are equal. Generations only grow and are never
// reused: a full write after a failed one, or after Open() found journals of
// higher generations, skips their numbers.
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
// and thread-safe (an AppendFile it returns is used by one thread at a
// time).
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

// A file open for appending (the journal); closed when destroyed. Not
// thread-safe.
class AppendFile {
 public:
  virtual ~AppendFile() = default;
  // Writes all of `data` at the end of the file. On an error a prefix of
  // `data` may have been written.
  virtual absl::Status Append(std::string_view data) = 0;
  // fdatasync(): the data appended so far (and the file size) are durable.
  // After a failure the file's state is unknown; callers do not retry on
  // the same file.
  virtual absl::Status Sync() = 0;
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
  // Creates `path` empty (truncating an existing file) for appending and
  // makes its folder entry durable (fsync of the containing folder).
  virtual absl::StatusOr<std::unique_ptr<AppendFile>> NewAppendFile(
      const std::string& path) = 0;
  // Opens the existing file `path` for appending at its end; NotFound if it
  // does not exist.
  virtual absl::StatusOr<std::unique_ptr<AppendFile>> OpenAppendFile(
      const std::string& path) = 0;
  // Cuts the regular file `path` to its first `size` bytes and fsyncs it.
  virtual absl::Status Truncate(const std::string& path, int64_t size) = 0;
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
  // Reports are appended to the journal until it holds at least this many
  // bytes; the report that reaches it then rewrites the index and starts a
  // new journal (see the top of this file). 0: no journal, every report
  // rewrites the index (about 1 ms each instead of 0.2 ms). >= 0; not
  // stored.
  int64_t journal_compact_bytes = int64_t{1} << 20;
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
  // replays the journal of its generation (truncating a torn tail), removes
  // leftover temp files, orphan blobs and journals of other generations,
  // and takes the folder's LOCK. Errors: InvalidArgument for bad options;
  // NotFound without an index and create_if_missing = false; DataLoss for a
  // corrupt or inconsistent index or journal, a missing or truncated blob,
  // or blobs or journals without an index (an empty league is never created
  // over them); FailedPrecondition for a config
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
  // anchors) and both entries' games. Stored by a journal append (see the
  // top of this file). Errors, with nothing changed except reports_rejected
  // in memory (nothing is written): NotFound for an unknown id,
  // InvalidArgument for a == b, Rate1vs1's errors (e.g. OutOfRange for an
  // extreme rating gap). IO errors: nothing changed in memory.
  absl::Status ReportResult(const Report& report);
  absl::Status ReportResult(int64_t a, int64_t b, Outcome outcome) {
    return ReportResult(Report{a, b, outcome});
  }

  // Applies reports in order (each sees the ratings the earlier ones left)
  // with one journal record (one fdatasync) for the whole batch, and returns
  // one status per report (the errors of ReportResult; a rejected report
  // changes nothing). The returned status is an IO error if the write
  // failed; then none of the batch is applied in memory.
  absl::StatusOr<std::vector<absl::Status>> ReportResults(
      const std::vector<Report>& reports);

  // Counts a request the caller rejected (requests_rejected; in memory,
  // stored with the next mutation).
  void CountRejectedRequest() { ++state_.counters.requests_rejected; }

  // Rewrites the index with the current state and starts a new, empty
  // journal (a full write; reports do this by themselves at
  // journal_compact_bytes). E.g. before copying the folder, or at shutdown
  // so that the next Open() replays nothing. IO errors: the state is
  // unchanged and the next mutation does a full write.
  absl::Status Compact();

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
  // <folder>/journal.<journal_generation()>.
  std::string JournalPath() const;
  // The generation of the index and journal (see the top of this file).
  int64_t journal_generation() const { return generation_; }
  // Bytes of intact records in the current journal (0 after a full write).
  int64_t journal_bytes() const { return journal_bytes_; }

  // The bytes index.json holds for the current state at the current journal
  // generation once the journal is folded in (see "SerializeIndex() and
  // generations" at the top of this file; tests compare leagues with it).
  std::string SerializeIndex() const;

 private:
  struct State {
    std::map<int64_t, Entry> entries;  // by id
    PayoffTable payoff;
    LeagueCounters counters;
    int64_t next_id = 0;
  };

  struct LoadedIndex {
    LeagueConfig config;
    State state;
    int64_t generation = 0;
    int64_t version = 0;
  };
  // The rating side of the entries a batch of reports touches, so a batch
  // is rated without copying the state.
  struct RatedEntry {
    Rating rating;
    int64_t games = 0;
    bool anchor = false;
  };
  using Overlay = std::map<int64_t, RatedEntry>;  // by id

  League(std::string folder, const LeagueConfig& config, int64_t max_blob_bytes,
         int64_t journal_compact_bytes, FileSystem* fs,
         std::unique_ptr<FileLock> lock, State state);

  static std::string Serialize(const LeagueConfig& config, const State& state,
                               int64_t generation);
  // Parses and validates index.json (all but the blob files).
  static absl::StatusOr<LoadedIndex> ParseIndex(const std::string& text);
  static absl::StatusOr<LoadedIndex> ParseIndexJson(const std::string& text);
  // Rates one report on `overlay` (which falls back to `entries` for ids it
  // does not hold yet): ratings and games, not the payoff. On error
  // `overlay` is unchanged.
  static absl::Status RateReport(const LeagueConfig& config,
                                 const std::map<int64_t, Entry>& entries,
                                 Overlay& overlay, const Report& report);
  // Makes a rated batch part of `state`: the overlay's ratings and games,
  // the payoff updates of `accepted` in order, games_reported, and the two
  // rejection counters from `counters`. Cannot fail.
  static void ApplyRated(const Overlay& overlay,
                         const std::vector<Report>& accepted,
                         const LeagueCounters& counters, State& state);
  // Replays the records of `text` (the journal at `path`) onto `state`.
  // Returns the length of the intact records (a torn tail beyond it is to
  // be truncated); DataLoss as described at the top of this file.
  static absl::StatusOr<size_t> ReplayJournal(const LeagueConfig& config,
                                              const std::string& path,
                                              std::string_view text,
                                              State& state);
  static bool BlobReferenced(const State& state, const std::string& sha);
  absl::StatusOr<int64_t> AddEntry(const CheckpointInfo& info,
                                   std::string_view blob, const Rating& rating,
                                   bool anchor);
  // Writes `state` as the index of a new generation (a full write; see the
  // top of this file) and deletes the old journal. On error the journal
  // needs a restart and nothing else changes.
  absl::Status WriteIndex(const State& state);
  // WriteIndex(next), then makes `next` the live state and deletes the
  // blobs that only entries in `dropped` referenced.
  absl::Status Commit(State next, const std::vector<Entry>& dropped);
  // Appends one record to the journal and syncs it (creating or opening the
  // file first). On error the journal needs a restart.
  absl::Status AppendToJournal(std::string_view record);

  std::string folder_;
  LeagueConfig config_;
  int64_t max_blob_bytes_;
  int64_t journal_compact_bytes_;
  FileSystem* fs_;
  std::unique_ptr<FileLock> lock_;
  State state_;

  // The journal of generation generation_.
  int64_t generation_ = 0;
  // The generation of the next full write: above every generation written,
  // tried or seen on disk.
  int64_t next_generation_ = 1;
  // Whether journal.<generation_> exists (else the first append creates
  // it).
  bool journal_exists_ = false;
  // Bytes of intact records in it.
  int64_t journal_bytes_ = 0;
  // The next mutation must do a full write (after a failed write, a failed
  // truncate of a torn tail, or a version 1 index).
  bool journal_restart_ = false;
  // Open while appending; nullptr until the first append of a generation.
  std::unique_ptr<AppendFile> journal_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_POOL_H_
