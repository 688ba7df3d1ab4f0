#include "league/league.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <functional>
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
#include "common/util/file_system.h"
#include "common/util/status_macros.h"
#include "common/util/strings.h"
#include "league/index_format.h"
#include "league/journal_format.h"
#include "league/payoff.h"
#include "league/sampling.h"
#include "league/sha256.h"
#include "league/trueskill.h"
#include "league/validation.h"

namespace luxrl::league {
namespace {

using ::luxrl::util::EndsWith;
using ::luxrl::util::Sv;

constexpr char kBlobDir[] = "blobs";
constexpr char kLockName[] = "LOCK";
constexpr char kTempSuffix[] = ".tmp";

// Entry order for eviction and recency: created_order, then id.
bool Older(const Entry& x, const Entry& y) {
  return x.created_order != y.created_order ? x.created_order < y.created_order
                                            : x.id < y.id;
}

std::string JournalPathFor(const std::string& folder, int64_t generation) {
  return absl::StrCat(folder, "/", JournalFileName(generation));
}

std::string DescribeConfigDifference(const LeagueConfig& stored,
                                     const LeagueConfig& wanted) {
  std::string out;
  for (const ConfigFieldDifference& d : ConfigDifferences(stored, wanted)) {
    absl::StrAppend(&out, out.empty() ? "" : ", ", Sv(d.field), " ", d.a,
                    " (stored) vs ", d.b, " (options)");
  }
  return out;
}

}  // namespace

std::string League::SerializeIndex() const {
  return ::luxrl::league::SerializeIndex(config_, state_, generation_);
}

League::League(std::string folder, const LeagueConfig& config,
               int64_t max_blob_bytes, int64_t journal_compact_bytes,
               util::FileSystem* fs, std::unique_ptr<util::FileLock> lock,
               State state)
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
  return absl::StrCat(folder_, "/", kIndexFileName);
}

std::string League::JournalPath() const {
  return JournalPathFor(folder_, generation_);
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
  util::FileSystem* fs =
      options.fs != nullptr ? options.fs : util::PosixFileSystem();
  const std::string index_path = absl::StrCat(folder, "/", kIndexFileName);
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
  const std::string lock_path = absl::StrCat(folder, "/", kLockName);
  absl::StatusOr<std::unique_ptr<util::FileLock>> locked = fs->Lock(lock_path);
  if (absl::IsFailedPrecondition(locked.status())) {
    return absl::FailedPreconditionError(
        absl::StrCat(lock_path,
                     " is locked: the league folder is already open (in this "
                     "or another process)"));
  }
  RETURN_IF_ERROR(locked.status());
  std::unique_ptr<util::FileLock> lock = *std::move(locked);
  RETURN_IF_ERROR(fs->CreateDir(blob_dir));
  ASSIGN_OR_RETURN(std::vector<std::string> blob_names, fs->List(blob_dir));
  // Journals by generation, and the highest generation seen (journals set
  // aside included: generations are never reused).
  std::map<int64_t, std::string> journals;
  int64_t max_generation = 0;
  ASSIGN_OR_RETURN(const std::vector<std::string> names, fs->List(folder));
  for (const std::string& name : names) {
    if (std::optional<int64_t> g = ParseJournalFileName(name)) {
      journals.emplace(*g, name);
      max_generation = std::max(max_generation, *g);
    } else if (std::optional<int64_t> g =
                   ParseMovedAsideJournalFileName(name)) {
      max_generation = std::max(max_generation, *g);
    }
  }
  // Journal sizes; an unknown size counts as records (never deleted).
  auto journal_size = [&](int64_t g) -> int64_t {
    absl::StatusOr<int64_t> size = fs->FileSize(JournalPathFor(folder, g));
    return size.ok() ? *size : -1;
  };
  const std::function<void(const std::string&)> log =
      options.log ? options.log : [](const std::string& line) {
        std::fprintf(stderr, "league: %s\n", line.c_str());
      };
  RecoveryCounters recovery;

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
    // Empty journals are left by an interrupted creation (below).
    std::vector<std::string> with_records;
    for (const auto& [g, name] : journals) {
      if (journal_size(g) != 0) with_records.push_back(name);
    }
    if (!with_records.empty()) {
      return absl::DataLossError(
          absl::StrCat(index_path, " is missing but ", folder, " holds ",
                       with_records.size(), " journal file(s) with records (",
                       with_records.front(),
                       "...); refusing to start an empty league over them"));
    }
    if (absl::Status s = config.Validate(); !s.ok()) {  // use_stored_config
      return absl::InvalidArgumentError(
          absl::StrCat("league config: ", s.message()));
    }
    ASSIGN_OR_RETURN(state.payoff, PayoffTable::Create(config.payoff_decay));
    // The journal first: index.json never names a journal that is not there.
    // (Above every generation seen, should leftovers name any.)
    if (!journals.empty() || max_generation > 0) {
      generation = max_generation + 1;
    }
    RETURN_IF_ERROR(
        fs->NewAppendFile(JournalPathFor(folder, generation)).status());
    journal_exists = true;
    RETURN_IF_ERROR(fs->WriteFileAtomic(
        index_path,
        ::luxrl::league::SerializeIndex(config, state, generation)));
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
    // A version 1 or 2 index is upgraded by the first mutation's full write
    // (version 1: before any journal follows it; version 2: so that the
    // journal's existence is guaranteed from then on).
    journal_restart = loaded.version < kIndexFormatVersion;
    // Every blob must be there with its size.
    std::map<std::string, int64_t> sizes;
    for (const auto& [id, entry] : state.entries) {
      auto [it, inserted] = sizes.emplace(entry.blob_sha256, entry.blob_size);
      if (!inserted && it->second != entry.blob_size) {
        return IndexCorruptError(
            absl::StrCat("entry ", id),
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
    const std::string path = JournalPathFor(folder, generation);
    if (journals.count(generation) > 0) {
      ASSIGN_OR_RETURN(std::string journal, fs->ReadFile(path));
      ASSIGN_OR_RETURN(const size_t intact,
                       ReplayJournal(config, path, journal, state));
      journal_exists = true;
      journal_bytes = static_cast<int64_t>(intact);
      if (intact < journal.size()) {
        // A torn, unacknowledged write (or damage to the last record, which
        // looks the same): cut it off, and say so. If the cut fails, never
        // append after it: the next mutation starts a new generation.
        const size_t dropped = journal.size() - intact;
        recovery.torn_tails_dropped = 1;
        recovery.torn_tail_bytes_dropped = static_cast<int64_t>(dropped);
        std::string line = absl::StrCat(
            path, ": dropped a torn tail of ", dropped, " bytes at offset ",
            intact, " (", DescribeJournalRecordAt(journal, intact),
            "); a write that was never acknowledged, or damage to the last "
            "record");
        if (absl::Status cut = fs->Truncate(path, journal_bytes); !cut.ok()) {
          journal_restart = true;
          absl::StrAppend(&line, "; cutting it off failed (", cut.ToString(),
                          "), so the next mutation starts a new journal");
        }
        log(line);
      }
    } else if (loaded.version >= 3) {
      return absl::DataLossError(absl::StrCat(
          path, " is missing: ", index_path, " (journal generation ",
          generation,
          ") is always followed by it, so the reports acknowledged since "
          "index.json was written are lost. Restore it if you can; to open "
          "the league without them, create it empty (touch ",
          path, ")"));
    }
  }

  // Journals of other generations. Older ones with records: a crash between
  // an index write and the deletion of the old journal (their reports are
  // in the index). Empty ones: an interrupted full write or creation. Newer
  // ones with records hold reports the index does not (e.g. index.json
  // restored from an older copy): moved aside, never replayed or deleted.
  // Failures here are harmless (the next Open tries again; generations are
  // never reused).
  std::set<std::string> taken(names.begin(), names.end());
  for (const auto& [g, name] : journals) {
    if (g == generation) continue;
    const std::string path = absl::StrCat(folder, "/", name);
    const int64_t size = journal_size(g);
    const std::string described = absl::StrCat(
        path, " (",
        size < 0 ? std::string("size unknown") : absl::StrCat(size, " bytes"),
        ", generation ", g, "; index.json's is ", generation, ")");
    if (size == 0 || g < generation) {
      if (size == 0) {
        ++recovery.empty_journals_deleted;
      } else {
        ++recovery.stale_journals_deleted;
      }
      const absl::Status deleted = fs->Delete(path);
      log(absl::StrCat(
          "deleted ", described,
          size == 0 ? ": empty" : ": older, its reports are in the index",
          deleted.ok() ? "" : absl::StrCat("; failed: ", deleted.ToString())));
      continue;
    }
    std::string aside;
    for (int64_t k = 0; aside.empty() || taken.count(aside) > 0; ++k) {
      aside = MovedAsideJournalFileName(g, k);
    }
    taken.insert(aside);
    const std::string aside_path = absl::StrCat(folder, "/", aside);
    const absl::Status moved = fs->Rename(path, aside_path);
    if (moved.ok()) ++recovery.journals_moved_aside;
    log(absl::StrCat(
        described,
        " is newer than the index: its reports are not in the "
        "league; ",
        moved.ok() ? "moved it aside to " : "moving it aside to ", aside_path,
        moved.ok() ? "" : absl::StrCat(" failed: ", moved.ToString())));
  }
  max_generation = std::max(max_generation, generation);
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
  league->recovery_ = recovery;
  return league;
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
  // The new generation's journal exists (empty, durable) before index.json
  // names it, so a missing journal always means lost reports. A failure
  // below leaves it empty: the next Open deletes it.
  absl::Status status =
      fs_->NewAppendFile(JournalPathFor(folder_, generation)).status();
  if (status.ok()) {
    status = fs_->WriteFileAtomic(IndexPath(), ::luxrl::league::SerializeIndex(
                                                   config_, state, generation));
  }
  if (!status.ok()) {
    journal_restart_ = true;
    return status;
  }
  const std::string old_journal = JournalPath();
  const bool had_journal = journal_exists_;
  generation_ = generation;
  journal_exists_ = true;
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
    absl::StatusOr<std::unique_ptr<util::AppendFile>> file =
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
  size_t pos = 0;
  while (pos < text.size()) {
    std::string_view payload;
    size_t end = 0;
    if (!IntactJournalRecordAt(text, pos, &payload, &end)) {
      // Torn (the last write, never acknowledged) unless an intact record
      // follows.
      if (std::optional<size_t> later = NextIntactJournalRecord(text, pos)) {
        return absl::DataLossError(absl::StrCat(
            path, " at offset ", pos,
            ": corrupt record (bad magic, length or CRC-32) followed by an "
            "intact record at offset ",
            *later));
      }
      return pos;
    }
    auto fail = [&](std::string_view what) {
      return absl::DataLossError(
          absl::StrCat(path, " at offset ", pos, ": ", Sv(what)));
    };
    absl::StatusOr<JournalRecord> record = DecodeJournalPayload(payload);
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
  if (initial_rating.has_value()) {
    RETURN_IF_ERROR(ValidateNewRating(config_.trueskill, *initial_rating,
                                      "initial rating"));
  }
  return AddEntry(info, blob,
                  initial_rating.value_or(config_.trueskill.NewRating()),
                  /*anchor=*/false);
}

absl::StatusOr<int64_t> League::AddAnchor(const CheckpointInfo& info,
                                          std::string_view blob,
                                          const Rating& rating) {
  RETURN_IF_ERROR(
      ValidateNewRating(config_.trueskill, rating, "anchor rating"));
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
      JournalPayloadBytes(accepted.size()) > kMaxJournalPayloadBytes) {
    // A full write.
    State next = state_;
    ApplyRated(overlay, accepted, counters, next);
    RETURN_IF_ERROR(Commit(std::move(next), {}));
    return statuses;
  }
  RETURN_IF_ERROR(AppendToJournal(EncodeJournalRecord(
      counters.reports_rejected, counters.requests_rejected, accepted)));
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
