// The league's checkpoint pool: every registered checkpoint (an opaque blob
// plus metadata), its TrueSkill rating, the payoff table between entries and
// the league's counters, kept durably under one folder (index.json, a
// write-ahead journal of reports, content-addressed blobs, a LOCK). The
// server (league_server) and in-process users (the learner) drive it; it
// never looks inside a blob.
//
// Contract: an OK return of a mutation is durable (survives kill -9 or power
// loss); a failed one leaves the in-memory state as it was. Open() validates
// everything it reads and reports damage as DataLoss, never a crash. The
// folder layout, file formats, failure modes and costs are described in
// league/FORMAT.md.
//
// Thread-safety: League is not thread-safe. The server serializes all calls
// (one thread, or a mutex around every call; const calls may run concurrently
// with each other, never with a mutation).
#ifndef LUXRL_LEAGUE_LEAGUE_H_
#define LUXRL_LEAGUE_LEAGUE_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/file_system.h"
#include "league/index_format.h"
#include "league/league_config.h"
#include "league/payoff.h"
#include "league/records.h"
#include "league/sampling.h"
#include "league/trueskill.h"

namespace luxrl::league {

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
  // new journal (see league/FORMAT.md). 0: no journal, every report
  // rewrites the index (about 1 ms each instead of 0.2 ms). >= 0; not
  // stored.
  int64_t journal_compact_bytes = int64_t{1} << 20;
  // nullptr: util::PosixFileSystem(). Must outlive the League.
  util::FileSystem* fs = nullptr;
  // Receives one line (no newline) for everything Open() repairs or finds
  // amiss without failing (see RecoveryCounters); empty: each line goes to
  // stderr as "league: <line>".
  std::function<void(const std::string& line)> log;
};

// What Open() repaired or set aside in the folder (league/FORMAT.md,
// "Recovery"); each is also logged through OpenOptions::log. Not stored:
// they describe this Open().
struct RecoveryCounters {
  // A torn or damaged tail of the current journal cut off (0 or 1), and its
  // bytes: reports that were never acknowledged, or damage to the last
  // record (which looks the same).
  int64_t torn_tails_dropped = 0;
  int64_t torn_tail_bytes_dropped = 0;
  // Journals of older generations with records, deleted: the index holds
  // their reports (a crash between an index write and the deletion).
  int64_t stale_journals_deleted = 0;
  // Empty journals of other generations (or without an index), deleted:
  // left by an interrupted full write or creation.
  int64_t empty_journals_deleted = 0;
  // Journals of newer generations with records, renamed to
  // journal.<G>.unexpected[-k] and never replayed: reports the index does
  // not hold (e.g. index.json restored from an older copy).
  int64_t journals_moved_aside = 0;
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
  // OpenOptions). Validates the whole index (see league/FORMAT.md),
  // replays the journal of its generation (truncating a torn tail), removes
  // leftover temp files and orphan blobs, deletes journals of other
  // generations whose reports the index holds (or that hold none) and moves
  // newer ones with records aside, logging and counting each repair
  // (recovery()), and takes the folder's LOCK. Errors: InvalidArgument for
  // bad options; NotFound without an index and create_if_missing = false;
  // DataLoss for a corrupt or inconsistent index or journal, a missing
  // journal (version 3 index: acknowledged reports are lost; the message
  // says how to open the league without them), a missing or truncated
  // blob, or blobs or journals with records without an index (an empty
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
  // for bad info (see CheckpointInfo), a blob over max_blob_bytes, or an
  // initial rating that is not finite or outside the bounds of
  // ValidateNewRating (league/validation.h: within 30 env.sigma of env.mu,
  // sigma in [env.sigma / 1000, 100 env.sigma], rateable against a new
  // entry), so that reports can always update it. IO errors: nothing changed.
  absl::StatusOr<int64_t> Register(
      const CheckpointInfo& info, std::string_view blob,
      std::optional<Rating> initial_rating = std::nullopt);

  // Adds an anchor: an entry with the fixed `rating` that is never evicted
  // and never re-rated (ReportResult only updates its opponent). The blob
  // may be empty (e.g. a scripted bot). Same validation (the rating's bounds
  // included) and idempotent retry rule as Register (the rating must match
  // too).
  absl::StatusOr<int64_t> AddAnchor(const CheckpointInfo& info,
                                    std::string_view blob,
                                    const Rating& rating);

  // Drops an entry (also an anchor) like an eviction. NotFound for an
  // unknown id.
  absl::Status Remove(int64_t id);

  // Records one game: TrueSkill (Rate1vs1 with the league's env; a draw is
  // rated as drawn) for the non-anchor side(s), the payoff table (also for
  // anchors) and both entries' games. Stored by a journal append (see
  // league/FORMAT.md). Errors, with nothing changed except reports_rejected in
  // memory (nothing is written): NotFound for an unknown id, InvalidArgument
  // for a == b, Rate1vs1's errors (e.g. OutOfRange for an extreme rating gap).
  // IO errors: nothing changed in memory.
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
  // What Open() repaired (see RecoveryCounters).
  const RecoveryCounters& recovery() const { return recovery_; }
  const LeagueConfig& config() const { return config_; }
  // The id the next new entry gets.
  int64_t next_id() const { return state_.next_id; }
  const std::string& folder() const { return folder_; }
  std::string BlobPath(const std::string& sha256_hex) const;
  std::string IndexPath() const;
  // <folder>/journal.<journal_generation()>.
  std::string JournalPath() const;
  // The generation of the index and journal (see league/FORMAT.md).
  int64_t journal_generation() const { return generation_; }
  // Bytes of intact records in the current journal (0 after a full write).
  int64_t journal_bytes() const { return journal_bytes_; }

  // The bytes index.json holds for the current state at the current journal
  // generation once the journal is folded in (see "SerializeIndex() and
  // generations" in league/FORMAT.md; tests compare leagues with it).
  std::string SerializeIndex() const;

 private:
  using State = LeagueState;
  // The rating side of the entries a batch of reports touches, so a batch
  // is rated without copying the state.
  struct RatedEntry {
    Rating rating;
    int64_t games = 0;
    bool anchor = false;
  };
  using Overlay = std::map<int64_t, RatedEntry>;  // by id

  League(std::string folder, const LeagueConfig& config, int64_t max_blob_bytes,
         int64_t journal_compact_bytes, util::FileSystem* fs,
         std::unique_ptr<util::FileLock> lock, State state);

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
  // be truncated); DataLoss as described in league/FORMAT.md.
  static absl::StatusOr<size_t> ReplayJournal(const LeagueConfig& config,
                                              const std::string& path,
                                              std::string_view text,
                                              State& state);
  static bool BlobReferenced(const State& state, const std::string& sha);
  absl::StatusOr<int64_t> AddEntry(const CheckpointInfo& info,
                                   std::string_view blob, const Rating& rating,
                                   bool anchor);
  // Writes `state` as the index of a new generation (a full write; see
  // league/FORMAT.md) and deletes the old journal. On error the journal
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
  util::FileSystem* fs_;
  std::unique_ptr<util::FileLock> lock_;
  State state_;

  // The journal of generation generation_.
  int64_t generation_ = 0;
  // The generation of the next full write: above every generation written,
  // tried or seen on disk.
  int64_t next_generation_ = 1;
  // Whether journal.<generation_> exists (else the first append creates
  // it; only after a version 1 or 2 index).
  bool journal_exists_ = false;
  // Bytes of intact records in it.
  int64_t journal_bytes_ = 0;
  // The next mutation must do a full write (after a failed write, a failed
  // truncate of a torn tail, or a version 1 index).
  bool journal_restart_ = false;
  // Open while appending; nullptr until the first append of a generation.
  std::unique_ptr<util::AppendFile> journal_;
  RecoveryCounters recovery_;
};

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_LEAGUE_H_
