#include "league/league.h"

#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_matchers.h"
#include "common/util/strings.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/payoff.h"
#include "league/sampling.h"
#include "league/sha256.h"
#include "league/testing/league_test_util.h"
#include "league/trueskill.h"
#include "nlohmann/json.hpp"
#include "zlib.h"

namespace luxrl::league {
namespace {

using ::luxrl::util::EndsWith;

namespace fs = std::filesystem;
using ::luxrl::league::testing::ForwardingFs;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::SizeIs;
using Json = nlohmann::json;

// ---------------------------------------------------------------------------
// Helpers.
// ---------------------------------------------------------------------------

// A fresh, empty folder for this test (and `suffix`).
std::string NewFolder(const std::string& suffix = "") {
  return testing::NewTestFolder("league_pool_test", suffix);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

std::vector<std::string> BlobFiles(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(folder + "/blobs")) {
    names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

CheckpointInfo Info(int64_t version, std::string player = "main") {
  return CheckpointInfo{std::move(player), version, 1000 * version, "cfg-abc"};
}

std::string BlobFor(int64_t version) {
  return absl::StrCat("weights of version ", version, std::string(100, 'x'));
}

OpenOptions Options(int64_t pool_limit = 0,
                    Eviction eviction = Eviction::kFifo) {
  OpenOptions options;
  options.config.pool_limit = pool_limit;
  options.config.eviction = eviction;
  return options;
}

std::vector<int64_t> Ids(const std::vector<Entry>& entries) {
  std::vector<int64_t> ids;
  for (const Entry& e : entries) ids.push_back(e.id);
  return ids;
}

void ExpectSameRating(const Rating& got, const Rating& want) {
  EXPECT_EQ(got.mu, want.mu);
  EXPECT_EQ(got.sigma, want.sigma);
}

// Rewrites index.json after `edit` changed its body, with a valid checksum,
// so that field validation (not the checksum) is what Open() trips over.
void EditBody(const std::string& folder,
              const std::function<void(Json& body)>& edit) {
  const std::string path = folder + "/index.json";
  Json index = Json::parse(ReadText(path));
  edit(index["body"]);
  const std::string body = index["body"].dump();
  char crc[9];
  std::snprintf(crc, sizeof(crc), "%08lx",
                crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                      static_cast<uInt>(body.size())));
  index["body_crc32"] = crc;
  WriteText(path, index.dump());
}

// The index text without body.journal_generation and the checksum: equal
// for leagues with the same state whatever their journal generations.
std::string StateOf(const std::string& index) {
  Json parsed = Json::parse(index);
  parsed["body"].erase("journal_generation");
  parsed.erase("body_crc32");
  return parsed.dump();
}

// Rewrites index.json with the given format version (for version 1 without
// journal_generation) and a valid checksum.
void SetIndexVersion(const std::string& folder, int version) {
  const std::string path = folder + "/index.json";
  Json index = Json::parse(ReadText(path));
  index["version"] = version;
  WriteText(path, index.dump());
  if (version == 1)
    EditBody(folder, [](Json& b) { b.erase("journal_generation"); });
}

void PutLe(std::string* out, uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  }
}

// A journal record as league/FORMAT.md documents it, built independently of the
// implementation: (a, b, outcome byte) reports; `count` overrides the
// stored report count.
std::string JournalRecord(
    const std::vector<std::tuple<int64_t, int64_t, uint8_t>>& reports,
    uint64_t reports_rejected, uint64_t requests_rejected,
    std::optional<uint32_t> count = std::nullopt) {
  std::string payload;
  PutLe(&payload, reports_rejected, 8);
  PutLe(&payload, requests_rejected, 8);
  PutLe(&payload, count.value_or(static_cast<uint32_t>(reports.size())), 4);
  for (const auto& [a, b, outcome] : reports) {
    PutLe(&payload, static_cast<uint64_t>(a), 8);
    PutLe(&payload, static_cast<uint64_t>(b), 8);
    payload.push_back(static_cast<char>(outcome));
  }
  std::string length;
  PutLe(&length, payload.size(), 4);
  uLong crc = crc32(0, reinterpret_cast<const Bytef*>(length.data()), 4);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(payload.data()),
              static_cast<uInt>(payload.size()));
  std::string record = "LXJ1" + length;
  PutLe(&record, crc, 4);
  return record + payload;
}

// Journal files (journal.*) in the folder, sorted.
std::vector<std::string> JournalFiles(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("journal.", 0) == 0) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// Expects the folder's only journal to be the league's current one, empty
// (right after a full write: created before index.json names it).
void ExpectOnlyAnEmptyJournal(const League& league) {
  EXPECT_THAT(JournalFiles(league.folder()),
              ElementsAre(fs::path(league.JournalPath()).filename().string()));
  EXPECT_EQ(fs::file_size(league.JournalPath()), 0u);
}

// Wraps the real file system and fails chosen operations.
class FaultyFs : public ForwardingFs {
 public:
  enum class JournalFault {
    kNone,
    kFailOpen,       // creating / opening the journal fails
    kFailAppend,     // the append fails, nothing written
    kPartialAppend,  // half of the record is written, then an error
    kFailSync,       // the whole record is written, fdatasync fails
  };
  // The next journal operation of that kind fails.
  void FailNextJournal(JournalFault fault) { journal_fault_ = fault; }
  void FailTruncate(bool fail) { fail_truncate_ = fail; }
  int appends() const { return appends_; }
  // The next WriteFileAtomic of a path ending in `suffix` fails. With
  // `after_rename`, it first writes the file for real (an error reported
  // after the rename, e.g. by the folder fsync).
  void FailNextWrite(std::string suffix, bool after_rename = false) {
    fail_suffix_ = std::move(suffix);
    fail_after_rename_ = after_rename;
  }
  void FailDeletes(bool fail) { fail_deletes_ = fail; }
  int writes() const { return writes_; }
  int index_writes() const { return index_writes_; }

  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override {
    ++writes_;
    if (EndsWith(path, "/index.json")) ++index_writes_;
    if (!fail_suffix_.empty() && EndsWith(path, fail_suffix_)) {
      fail_suffix_.clear();
      if (fail_after_rename_) {
        EXPECT_OK(real_->WriteFileAtomic(path, data));
        return absl::UnavailableError("injected: folder fsync failed");
      }
      return absl::ResourceExhaustedError("injected: disk full");
    }
    return real_->WriteFileAtomic(path, data);
  }
  absl::Status Delete(const std::string& path) override {
    if (fail_deletes_) return absl::PermissionDeniedError("injected");
    return real_->Delete(path);
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> NewAppendFile(
      const std::string& path) override {
    return Wrap(real_->NewAppendFile(path));
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> OpenAppendFile(
      const std::string& path) override {
    return Wrap(real_->OpenAppendFile(path));
  }
  absl::Status Truncate(const std::string& path, int64_t size) override {
    if (fail_truncate_) return absl::PermissionDeniedError("injected");
    return real_->Truncate(path, size);
  }

 private:
  class File : public util::AppendFile {
   public:
    File(FaultyFs* fs, std::unique_ptr<util::AppendFile> real)
        : fs_(fs), real_(std::move(real)) {}
    absl::Status Append(std::string_view data) override {
      ++fs_->appends_;
      switch (fs_->Take(
          {JournalFault::kFailAppend, JournalFault::kPartialAppend})) {
        case JournalFault::kFailAppend:
          return absl::ResourceExhaustedError("injected: disk full");
        case JournalFault::kPartialAppend:
          EXPECT_OK(real_->Append(data.substr(0, data.size() / 2)));
          return absl::ResourceExhaustedError("injected: short write");
        default:
          return real_->Append(data);
      }
    }
    absl::Status Sync() override {
      if (fs_->Take({JournalFault::kFailSync}) == JournalFault::kFailSync) {
        return absl::UnavailableError("injected: fdatasync failed");
      }
      return real_->Sync();
    }

   private:
    FaultyFs* fs_;
    std::unique_ptr<util::AppendFile> real_;
  };

  // The pending fault if it is one of `kinds` (then cleared), else kNone.
  JournalFault Take(std::initializer_list<JournalFault> kinds) {
    for (JournalFault kind : kinds) {
      if (journal_fault_ == kind) {
        journal_fault_ = JournalFault::kNone;
        return kind;
      }
    }
    return JournalFault::kNone;
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> Wrap(
      absl::StatusOr<std::unique_ptr<util::AppendFile>> file) {
    if (Take({JournalFault::kFailOpen}) == JournalFault::kFailOpen) {
      return absl::PermissionDeniedError("injected: cannot open the journal");
    }
    if (!file.ok()) return file.status();
    return std::unique_ptr<util::AppendFile>(
        std::make_unique<File>(this, *std::move(file)));
  }

  JournalFault journal_fault_ = JournalFault::kNone;
  bool fail_truncate_ = false;
  int appends_ = 0;
  std::string fail_suffix_;
  bool fail_after_rename_ = false;
  bool fail_deletes_ = false;
  int writes_ = 0;
  int index_writes_ = 0;
};

// ---------------------------------------------------------------------------
// SHA-256.
// ---------------------------------------------------------------------------

TEST(Sha256Test, StandardVectors) {
  EXPECT_EQ(Sha256Hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(
      Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
      "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(
      Sha256Hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmn"
                "hijklmnoijklmnopjklmnopqklmnopqrlmnopqrsmnopqrstnopqrstu"),
      "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(Sha256Hex(million),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256Test, StreamingInOddPiecesMatchesOneShot) {
  std::string data;
  for (int i = 0; i < 1000; ++i) data.push_back(static_cast<char>(i * 7));
  const std::string want = Sha256Hex(data);
  for (size_t piece : {1, 3, 55, 56, 63, 64, 65, 127, 999}) {
    Sha256 hasher;
    for (size_t pos = 0; pos < data.size(); pos += piece) {
      hasher.Update(std::string_view(data).substr(pos, piece));
    }
    EXPECT_EQ(DigestToHex(hasher.Finish()), want) << piece;
    // Finish() resets.
    EXPECT_EQ(DigestToHex(hasher.Finish()), Sha256Hex(""));
  }
  // Lengths around the padding boundary.
  for (size_t n = 50; n < 70; ++n) {
    Sha256 hasher;
    hasher.Update(std::string_view(data).substr(0, n));
    EXPECT_EQ(DigestToHex(hasher.Finish()),
              DigestToHex(Sha256Digest(data.substr(0, n))));
  }
}

TEST(Sha256Test, IsSha256Hex) {
  EXPECT_TRUE(IsSha256Hex(Sha256Hex("x")));
  EXPECT_FALSE(IsSha256Hex(""));
  EXPECT_FALSE(IsSha256Hex(std::string(63, 'a')));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'A')));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'g')));
  EXPECT_FALSE(IsSha256Hex(Sha256Hex("x") + ".tmp"));
}

// ---------------------------------------------------------------------------
// Registration, lookups, blobs.
// ---------------------------------------------------------------------------

TEST(LeagueTest, RegisterGetAndBlobRoundTripWithDedup) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  EXPECT_EQ(league->size(), 0u);
  EXPECT_EQ(league->next_id(), 0);

  const std::string same = "identical bytes \0 with a zero";
  ASSERT_OK_AND_ASSIGN(int64_t a, league->Register(Info(1), same));
  ASSERT_OK_AND_ASSIGN(int64_t b, league->Register(Info(2), same));
  const std::string other(70000, '\xff');
  ASSERT_OK_AND_ASSIGN(int64_t c, league->Register(Info(3, "exploiter"), other,
                                                   Rating{20.0, 5.0}));
  EXPECT_EQ(a, 0);
  EXPECT_EQ(b, 1);
  EXPECT_EQ(c, 2);
  EXPECT_EQ(league->next_id(), 3);
  EXPECT_EQ(league->counters().registered, 3);

  ASSERT_OK_AND_ASSIGN(Entry e, league->Get(c));
  EXPECT_EQ(e.id, 2);
  EXPECT_EQ(e.player_id, "exploiter");
  EXPECT_EQ(e.policy_version, 3);
  EXPECT_EQ(e.env_steps, 3000);
  EXPECT_EQ(e.config_hash, "cfg-abc");
  EXPECT_EQ(e.blob_sha256, Sha256Hex(other));
  EXPECT_EQ(e.blob_size, 70000);
  EXPECT_EQ(e.created_order, 2);
  ExpectSameRating(e.rating, Rating{20.0, 5.0});
  EXPECT_EQ(e.games, 0);
  EXPECT_FALSE(e.anchor);
  ASSERT_OK_AND_ASSIGN(Entry first, league->Get(a));
  ExpectSameRating(first.rating, TrueSkillEnv().NewRating());

  ASSERT_OK_AND_ASSIGN(std::string blob_a, league->ReadBlob(a));
  ASSERT_OK_AND_ASSIGN(std::string blob_b, league->ReadBlob(b));
  ASSERT_OK_AND_ASSIGN(std::string blob_c, league->ReadBlob(c));
  EXPECT_EQ(blob_a, same);
  EXPECT_EQ(blob_b, same);
  EXPECT_EQ(blob_c, other);
  // Identical content is stored once.
  EXPECT_THAT(BlobFiles(folder), ::testing::UnorderedElementsAre(
                                     Sha256Hex(same), Sha256Hex(other)));
  EXPECT_OK(league->VerifyBlobs());
  EXPECT_THAT(Ids(league->List()), ElementsAre(0, 1, 2));

  // An exact retry returns the same id and changes nothing.
  const std::string before = league->SerializeIndex();
  ASSERT_OK_AND_ASSIGN(int64_t again, league->Register(Info(2), same));
  EXPECT_EQ(again, b);
  EXPECT_EQ(league->SerializeIndex(), before);
  // Same player and version with other content: AlreadyExists.
  EXPECT_THAT(league->Register(Info(2), "different"),
              StatusIs(absl::StatusCode::kAlreadyExists, HasSubstr("entry 1")));
  CheckpointInfo steps = Info(2);
  steps.env_steps = 1;
  EXPECT_THAT(league->Register(steps, same),
              StatusIs(absl::StatusCode::kAlreadyExists));
  EXPECT_EQ(league->SerializeIndex(), before);
  // An empty blob is fine.
  ASSERT_OK_AND_ASSIGN(int64_t empty, league->Register(Info(4), ""));
  ASSERT_OK_AND_ASSIGN(std::string blob_empty, league->ReadBlob(empty));
  EXPECT_EQ(blob_empty, "");

  EXPECT_THAT(league->Get(99), StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(league->ReadBlob(99), StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(league->Get(-1), StatusIs(absl::StatusCode::kNotFound));
}

TEST(LeagueTest, RejectsBadRegistrations) {
  const std::string folder = NewFolder();
  OpenOptions options = Options();
  options.max_blob_bytes = 10;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  auto bad = [&](CheckpointInfo info, std::string blob, const char* what) {
    EXPECT_THAT(league->Register(info, blob),
                StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(what)));
  };
  bad(Info(1, ""), "b", "player_id");
  bad(Info(1, std::string(257, 'p')), "b", "player_id");
  bad(Info(1, "tab\there"), "b", "printable ASCII");
  bad(Info(1, "caf\xc3\xa9"), "b", "printable ASCII");
  bad(Info(-1), "b", "policy_version");
  CheckpointInfo steps = Info(1);
  steps.env_steps = -5;
  bad(steps, "b", "env_steps");
  CheckpointInfo hash = Info(1);
  hash.config_hash = std::string(300, 'h');
  bad(hash, "b", "config_hash");
  bad(Info(1), std::string(11, 'b'), "limit is 10");
  EXPECT_THAT(league->Register(Info(1), "b", Rating{25, 0}),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("sigma")));
  EXPECT_THAT(league->AddAnchor(Info(1), "b", Rating{NAN, 1}),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_EQ(league->size(), 0u);
  EXPECT_EQ(league->next_id(), 0);
  EXPECT_TRUE(BlobFiles(folder).empty());
  ASSERT_OK(league->Register(Info(1), std::string(10, 'b')).status());
}

// Hardening item 8: a rating handed in from outside must be one that
// reports can update; the bounds are relative to the league's TrueSkill env
// (league/validation.h): |mu - env.mu| <= 30 env.sigma, sigma in
// [1e-3, 100] env.sigma, and rateable against a new entry in every outcome.
TEST(LeagueTest, RatingsNoReportCouldUpdateAreRejected) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  const TrueSkillEnv env;  // the env of Options()
  const std::vector<Rating> poison = {
      {1e308, 1e-308},  // the issue's example: every report with it failed
      {1e300, 1e-300},
      {25, 5e-324},
      {-25, 1e20},
      {env.mu + 1e4, 1},  // no report against the pool could reach it
      {env.mu - 1e4, 1},
      {env.mu + 31 * env.sigma, env.sigma},
      {env.mu, 1e4},  // the library's variance comes out negative
      {env.mu, 101 * env.sigma},
      {env.mu, 1e-6},  // too certain to ever move
      {env.mu, 0.9e-3 * env.sigma},
  };
  for (const Rating& r : poison) {
    SCOPED_TRACE(absl::StrCat("rating (", r.mu, ", ", r.sigma, ")"));
    EXPECT_THAT(league->Register(Info(1), "b", r),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("initial rating")));
    EXPECT_THAT(league->AddAnchor(Info(1, "bot"), "b", r),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("anchor rating")));
  }
  EXPECT_EQ(league->size(), 0u);
  EXPECT_EQ(league->next_id(), 0);
  // Every corner of the bounds is accepted, and a report against a new entry
  // moves it in every outcome.
  int64_t version = 0;
  for (const double mu : {env.mu - 30 * env.sigma, env.mu + 30 * env.sigma}) {
    for (const double sigma : {1e-3 * env.sigma, 100 * env.sigma}) {
      SCOPED_TRACE(absl::StrCat("corner (", mu, ", ", sigma, ")"));
      ASSERT_OK_AND_ASSIGN(
          const int64_t corner,
          league->Register(Info(version++), "c", Rating{mu, sigma}));
      ASSERT_OK_AND_ASSIGN(const int64_t fresh,
                           league->Register(Info(version++), "f"));
      ASSERT_OK(
          league->AddAnchor(Info(version++, "bot"), "a", Rating{mu, sigma})
              .status());
      for (const Outcome outcome :
           {Outcome::kWin, Outcome::kLoss, Outcome::kDraw}) {
        const Rating before = league->Get(corner)->rating;
        ASSERT_OK(league->ReportResult(corner, fresh, outcome));
        const Rating after = league->Get(corner)->rating;
        EXPECT_TRUE(after.mu != before.mu || after.sigma != before.sigma);
      }
    }
  }
  // The env's own new rating and ordinary ones are fine, of course.
  ASSERT_OK(league->Register(Info(100), "n", env.NewRating()).status());
  ASSERT_OK(league->AddAnchor(Info(101, "bot"), "n", Rating{40, 0.5}).status());
}

TEST(LeagueTest, BadOptions) {
  OpenOptions options = Options(-1);
  EXPECT_THAT(
      League::Open(NewFolder(), options),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("pool_limit")));
  options = Options();
  options.config.payoff_decay = 0;
  EXPECT_THAT(League::Open(NewFolder(), options),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("decay")));
  options = Options();
  options.config.trueskill.sigma = -1;
  EXPECT_THAT(
      League::Open(NewFolder(), options),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("TrueSkill")));
  EXPECT_THAT(League::Open("", Options()),
              StatusIs(absl::StatusCode::kInvalidArgument));
  options = Options();
  options.journal_compact_bytes = -1;
  EXPECT_THAT(League::Open(NewFolder(), options),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("journal_compact_bytes")));
  EXPECT_EQ(EvictionName(Eviction::kLowestRating), "lowest_rating");
  ASSERT_OK_AND_ASSIGN(Eviction e, ParseEviction("fifo"));
  EXPECT_EQ(e, Eviction::kFifo);
  EXPECT_THAT(ParseEviction("lifo"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("fifo, lowest_rating")));
}

// ---------------------------------------------------------------------------
// Eviction and anchors.
// ---------------------------------------------------------------------------

TEST(LeagueTest, FifoEvictsTheOldestAndCleansPayoffAndBlobs) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options(3)));
  for (int v = 0; v < 3; ++v) {
    ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
  }
  ASSERT_OK(league->ReportResult(0, 1, Outcome::kWin));
  ASSERT_OK(league->ReportResult(1, 2, Outcome::kDraw));
  EXPECT_EQ(league->payoff().num_pairs(), 2u);

  // The fourth shares entry 1's blob.
  ASSERT_OK_AND_ASSIGN(int64_t id3, league->Register(Info(3), BlobFor(1)));
  EXPECT_EQ(id3, 3);
  EXPECT_THAT(Ids(league->List()), ElementsAre(1, 2, 3));
  EXPECT_EQ(league->counters().evicted, 1);
  EXPECT_EQ(league->payoff().num_pairs(), 1u);  // (0, 1) is gone
  EXPECT_EQ(league->payoff().Games(0, 1), 0.0);
  EXPECT_GT(league->payoff().Games(1, 2), 0.0);
  EXPECT_THAT(BlobFiles(folder),
              ::testing::UnorderedElementsAre(Sha256Hex(BlobFor(1)),
                                              Sha256Hex(BlobFor(2))));

  // Evicting entry 1 keeps the blob entry 3 still uses.
  ASSERT_OK(league->Register(Info(4), BlobFor(4)).status());
  EXPECT_THAT(Ids(league->List()), ElementsAre(2, 3, 4));
  EXPECT_EQ(league->payoff().num_pairs(), 0u);
  ASSERT_OK_AND_ASSIGN(std::string blob3, league->ReadBlob(3));
  EXPECT_EQ(BlobFiles(folder).size(), 3u);
  EXPECT_EQ(blob3, BlobFor(1));
  // Entry 2's blob goes with it.
  ASSERT_OK(league->Register(Info(5), BlobFor(5)).status());
  EXPECT_THAT(Ids(league->List()), ElementsAre(3, 4, 5));
  EXPECT_THAT(
      BlobFiles(folder),
      ::testing::UnorderedElementsAre(
          Sha256Hex(BlobFor(1)), Sha256Hex(BlobFor(4)), Sha256Hex(BlobFor(5))));
  EXPECT_EQ(league->counters().evicted, 3);
  // Ids are never reused.
  EXPECT_EQ(league->next_id(), 6);
  EXPECT_THAT(league->Get(0), StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(league->ReportResult(0, 3, Outcome::kWin),
              StatusIs(absl::StatusCode::kNotFound));

  // The newcomer has the content of the entry it evicts: the blob stays.
  ASSERT_OK_AND_ASSIGN(auto one, League::Open(NewFolder("_one"), Options(1)));
  ASSERT_OK(one->Register(Info(0), "same").status());
  ASSERT_OK_AND_ASSIGN(int64_t second, one->Register(Info(1), "same"));
  EXPECT_THAT(Ids(one->List()), ElementsAre(second));
  ASSERT_OK_AND_ASSIGN(std::string blob, one->ReadBlob(second));
  EXPECT_EQ(blob, "same");
}

TEST(LeagueTest, LowestRatingEvictsTheLowestExposeTiesOldest) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(
      auto league, League::Open(folder, Options(3, Eviction::kLowestRating)));
  ASSERT_OK(league->Register(Info(0), BlobFor(0), Rating{30, 2}).status());
  ASSERT_OK(league->Register(Info(1), BlobFor(1), Rating{20, 2}).status());
  ASSERT_OK(league->Register(Info(2), BlobFor(2), Rating{26, 1}).status());
  // Expose (mu - 3 sigma): 24, 14, 23. Entry 1 goes, though it is not the
  // oldest.
  ASSERT_OK(league->Register(Info(3), BlobFor(3), Rating{25, 8}).status());
  EXPECT_THAT(Ids(league->List()), ElementsAre(0, 2, 3));
  // Entry 3 (expose 1) goes next, not the newcomer (also expose 1).
  ASSERT_OK(league->Register(Info(4), BlobFor(4), Rating{25, 8}).status());
  EXPECT_THAT(Ids(league->List()), ElementsAre(0, 2, 4));
  // Ratings move with reports: 2 beats 4 and 0 loses to 4 repeatedly...
  for (int i = 0; i < 20; ++i) {
    ASSERT_OK(league->ReportResult(4, 0, Outcome::kWin));
  }
  const double e0 = Expose(league->config().trueskill, league->Get(0)->rating);
  const double e2 = Expose(league->config().trueskill, league->Get(2)->rating);
  const double e4 = Expose(league->config().trueskill, league->Get(4)->rating);
  ASSERT_LT(e0, e2);
  ASSERT_LT(e0, e4);
  ASSERT_OK(league->Register(Info(5), BlobFor(5)).status());
  EXPECT_THAT(Ids(league->List()), ElementsAre(2, 4, 5));

  // Equal ratings: the oldest goes.
  const std::string folder2 = NewFolder("_ties");
  ASSERT_OK_AND_ASSIGN(
      auto ties, League::Open(folder2, Options(2, Eviction::kLowestRating)));
  for (int v = 0; v < 4; ++v) {
    ASSERT_OK(ties->Register(Info(v), BlobFor(v)).status());
  }
  EXPECT_THAT(Ids(ties->List()), ElementsAre(2, 3));
}

TEST(LeagueTest, AnchorsAreNeverEvictedNorReRated) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(
      auto league, League::Open(folder, Options(2, Eviction::kLowestRating)));
  const Rating bot_rating{10.0, 1.0};  // expose 7: the lowest of all
  ASSERT_OK_AND_ASSIGN(
      int64_t bot, league->AddAnchor(Info(0, "scripted_bot"), "", bot_rating));
  ASSERT_OK_AND_ASSIGN(int64_t bot2, league->AddAnchor(Info(0, "random_bot"),
                                                       "rnd", Rating{5, 2}));
  EXPECT_EQ(league->num_anchors(), 2u);
  EXPECT_EQ(league->counters().anchors_added, 2);
  // Anchors do not count towards the limit.
  std::vector<int64_t> ids;
  for (int v = 0; v < 6; ++v) {
    ASSERT_OK_AND_ASSIGN(int64_t id, league->Register(Info(v), BlobFor(v)));
    ids.push_back(id);
    ASSERT_OK(league->ReportResult(id, bot, Outcome::kLoss));
    ASSERT_OK(league->ReportResult(bot2, id, Outcome::kDraw));
  }
  EXPECT_EQ(league->size(), 4u);
  ASSERT_OK_AND_ASSIGN(Entry anchor, league->Get(bot));
  EXPECT_TRUE(anchor.anchor);
  ExpectSameRating(anchor.rating, bot_rating);
  EXPECT_EQ(anchor.games, 6);  // the games are counted, the rating is fixed
  ASSERT_OK_AND_ASSIGN(Entry anchor2, league->Get(bot2));
  ExpectSameRating(anchor2.rating, Rating{5, 2});

  // The opponent is rated exactly as Rate1vs1 rates it.
  const TrueSkillEnv env;
  const int64_t last = ids.back();
  ASSERT_OK_AND_ASSIGN(Entry before, league->Get(last));
  ASSERT_OK(league->ReportResult(last, bot, Outcome::kWin));
  ASSERT_OK_AND_ASSIGN(auto want, Rate1vs1(env, before.rating, bot_rating,
                                           /*drawn=*/false));
  ExpectSameRating(league->Get(last)->rating, want.first);
  ExpectSameRating(league->Get(bot)->rating, bot_rating);
  // The payoff table still records games with anchors.
  PayoffTable payoff;
  ASSERT_OK(payoff.Update(last, bot, Outcome::kLoss));
  ASSERT_OK(payoff.Update(last, bot, Outcome::kWin));
  EXPECT_EQ(league->payoff().Counts(last, bot).wins,
            payoff.Counts(last, bot).wins);
  EXPECT_EQ(league->payoff().Counts(last, bot).losses,
            payoff.Counts(last, bot).losses);

  // Anchor against anchor: the payoff moves, the ratings do not.
  ASSERT_OK(league->ReportResult(bot, bot2, Outcome::kWin));
  ExpectSameRating(league->Get(bot)->rating, bot_rating);
  ExpectSameRating(league->Get(bot2)->rating, Rating{5, 2});
  EXPECT_EQ(league->payoff().Counts(bot, bot2).wins, 1.0);

  // An anchor retry is idempotent; a different rating is a conflict.
  ASSERT_OK_AND_ASSIGN(int64_t again, league->AddAnchor(Info(0, "scripted_bot"),
                                                        "", bot_rating));
  EXPECT_EQ(again, bot);
  EXPECT_THAT(league->AddAnchor(Info(0, "scripted_bot"), "", Rating{11, 1}),
              StatusIs(absl::StatusCode::kAlreadyExists));
  // Remove drops an anchor on request.
  ASSERT_OK(league->Remove(bot2));
  EXPECT_EQ(league->num_anchors(), 1u);
  EXPECT_EQ(league->counters().removed, 1);
  EXPECT_EQ(league->payoff().Games(bot, bot2), 0.0);
  EXPECT_THAT(league->Remove(bot2), StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(BlobFiles(folder),
              ::testing::Not(::testing::Contains(Sha256Hex("rnd"))));
}

// ---------------------------------------------------------------------------
// Reports.
// ---------------------------------------------------------------------------

TEST(LeagueTest, ReportsRateExactlyLikeRate1vs1AndPayoffLikePayoffTable) {
  const std::string folder = NewFolder();
  OpenOptions options = Options();
  options.config.trueskill.draw_probability = 0.2;
  options.config.trueskill.tau = 0.1;
  options.config.payoff_decay = 0.95;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  const TrueSkillEnv& env = options.config.trueskill;
  std::map<int64_t, Rating> ratings;
  for (int v = 0; v < 5; ++v) {
    const Rating initial{20.0 + v, 3.0 + 0.5 * v};
    ASSERT_OK_AND_ASSIGN(int64_t id,
                         league->Register(Info(v), BlobFor(v), initial));
    ratings[id] = initial;
  }
  ASSERT_OK_AND_ASSIGN(PayoffTable payoff, PayoffTable::Create(0.95));
  std::mt19937_64 rng(7);
  for (int i = 0; i < 300; ++i) {
    const int64_t a = static_cast<int64_t>(rng() % 5);
    const int64_t b = (a + 1 + static_cast<int64_t>(rng() % 4)) % 5;
    const Outcome outcome = static_cast<Outcome>(rng() % 3);
    ASSERT_OK(league->ReportResult(a, b, outcome));
    if (outcome == Outcome::kLoss) {
      ASSERT_OK_AND_ASSIGN(auto r,
                           Rate1vs1(env, ratings[b], ratings[a], false));
      ratings[b] = r.first;
      ratings[a] = r.second;
    } else {
      ASSERT_OK_AND_ASSIGN(auto r, Rate1vs1(env, ratings[a], ratings[b],
                                            outcome == Outcome::kDraw));
      ratings[a] = r.first;
      ratings[b] = r.second;
    }
    ASSERT_OK(payoff.Update(a, b, outcome));
  }
  for (const auto& [id, rating] : ratings) {
    ExpectSameRating(league->Get(id)->rating, rating);
  }
  const PayoffSnapshot want = payoff.Snapshot();
  const PayoffSnapshot got = league->payoff().Snapshot();
  ASSERT_EQ(got.rows.size(), want.rows.size());
  for (size_t i = 0; i < want.rows.size(); ++i) {
    EXPECT_EQ(got.rows[i].a, want.rows[i].a);
    EXPECT_EQ(got.rows[i].b, want.rows[i].b);
    EXPECT_EQ(got.rows[i].wins, want.rows[i].wins);
    EXPECT_EQ(got.rows[i].draws, want.rows[i].draws);
    EXPECT_EQ(got.rows[i].losses, want.rows[i].losses);
  }
  EXPECT_EQ(league->counters().games_reported, 300);
  int64_t games = 0;
  for (const Entry& e : league->List()) games += e.games;
  EXPECT_EQ(games, 600);
}

TEST(LeagueTest, RejectedReportsChangeNothing) {
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  const TrueSkillEnv env;
  // Each can play a new entry, but not each other: the library raises when
  // -125 beats 175 (a gap of 50 c).
  const Rating low{env.mu - 150, 0.5};
  const Rating high{env.mu + 150, 0.5};
  ASSERT_OK(league->Register(Info(0), "a", low).status());
  ASSERT_OK(league->Register(Info(1), "b", high).status());
  ASSERT_THAT(Rate1vs1(env, low, high, false),
              StatusIs(absl::StatusCode::kOutOfRange));
  const std::string disk = ReadText(folder + "/index.json");
  EXPECT_THAT(league->ReportResult(0, 1, Outcome::kWin),
              StatusIs(absl::StatusCode::kOutOfRange,
                       AllOf(HasSubstr("entry 0 win against entry 1"),
                             HasSubstr("FloatingPointError"))));
  EXPECT_THAT(league->ReportResult(1, 0, Outcome::kLoss),
              StatusIs(absl::StatusCode::kOutOfRange));
  EXPECT_THAT(league->ReportResult(0, 0, Outcome::kWin),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(league->ReportResult(0, 7, Outcome::kDraw),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("7")));
  EXPECT_EQ(league->payoff().num_pairs(), 0u);
  EXPECT_EQ(league->Get(0)->games, 0);
  ExpectSameRating(league->Get(1)->rating, high);
  EXPECT_EQ(league->counters().games_reported, 0);
  EXPECT_EQ(league->counters().reports_rejected, 4);
  // No write at all for rejected reports (no index write, no journal
  // record); the count rides along with the next mutation.
  EXPECT_EQ(ReadText(folder + "/index.json"), disk);
  ExpectOnlyAnEmptyJournal(*league);
  EXPECT_EQ(league->journal_bytes(), 0);
  league->CountRejectedRequest();
  EXPECT_EQ(league->counters().requests_rejected, 1);
  ASSERT_OK(league->Register(Info(2), "c").status());
  EXPECT_EQ(ReadText(folder + "/index.json"), league->SerializeIndex());
  // Counted after the last full write: stored in the next journal record.
  EXPECT_THAT(league->ReportResult(2, 2, Outcome::kWin),
              StatusIs(absl::StatusCode::kInvalidArgument));
  league->CountRejectedRequest();
  ASSERT_OK(league->ReportResult(2, 0, Outcome::kWin));
  EXPECT_EQ(ReadText(league->JournalPath()),
            JournalRecord({{2, 0, 0}}, /*reports_rejected=*/5,
                          /*requests_rejected=*/2));
  const std::string live = league->SerializeIndex();
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, Options()));
  EXPECT_EQ(league->counters().reports_rejected, 5);
  EXPECT_EQ(league->counters().requests_rejected, 2);
  EXPECT_EQ(league->SerializeIndex(), live);
}

TEST(LeagueTest, BatchedReportsApplyInOrderWithOneWrite) {
  FaultyFs faulty;
  OpenOptions options = Options();
  options.fs = &faulty;
  ASSERT_OK_AND_ASSIGN(auto batched, League::Open(NewFolder("_a"), options));
  ASSERT_OK_AND_ASSIGN(auto single, League::Open(NewFolder("_b"), Options()));
  for (League* league : {batched.get(), single.get()}) {
    for (int v = 0; v < 3; ++v) {
      ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
    }
  }
  const std::vector<Report> reports = {
      {0, 1, Outcome::kWin},  {1, 9, Outcome::kWin},  {1, 2, Outcome::kDraw},
      {2, 2, Outcome::kLoss}, {0, 1, Outcome::kLoss}, {2, 0, Outcome::kWin}};
  const int writes = faulty.index_writes();
  const int appends = faulty.appends();
  ASSERT_OK_AND_ASSIGN(std::vector<absl::Status> statuses,
                       batched->ReportResults(reports));
  // One journal record for the batch (the accepted reports only), no index
  // write.
  EXPECT_EQ(faulty.appends(), appends + 1);
  EXPECT_EQ(faulty.index_writes(), writes);
  EXPECT_EQ(ReadText(batched->JournalPath()),
            JournalRecord({{0, 1, 0}, {1, 2, 1}, {0, 1, 2}, {2, 0, 0}},
                          /*reports_rejected=*/2, /*requests_rejected=*/0));
  ASSERT_EQ(statuses.size(), reports.size());
  EXPECT_OK(statuses[0]);
  EXPECT_THAT(statuses[1], StatusIs(absl::StatusCode::kNotFound));
  EXPECT_OK(statuses[2]);
  EXPECT_THAT(statuses[3], StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_OK(statuses[4]);
  EXPECT_OK(statuses[5]);
  for (const Report& r : reports) (void)single->ReportResult(r);
  // The same ratings, payoff and counters as one call per report.
  EXPECT_EQ(batched->SerializeIndex(), single->SerializeIndex());
  EXPECT_EQ(batched->counters().games_reported, 4);
  EXPECT_EQ(batched->counters().reports_rejected, 2);

  // An empty batch, and one with only bad reports, writes nothing.
  ASSERT_OK_AND_ASSIGN(statuses, batched->ReportResults({}));
  EXPECT_TRUE(statuses.empty());
  ASSERT_OK_AND_ASSIGN(statuses, batched->ReportResults({{5, 6}}));
  EXPECT_EQ(faulty.appends(), appends + 1);
  EXPECT_EQ(faulty.index_writes(), writes);
}

// ---------------------------------------------------------------------------
// Lookups and sampling.
// ---------------------------------------------------------------------------

TEST(LeagueTest, LeaderboardSortsByExpose) {
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(NewFolder(), Options()));
  ASSERT_OK(league->Register(Info(0), "0", Rating{30, 3}).status());  // 21
  ASSERT_OK(league->Register(Info(1), "1", Rating{40, 1}).status());  // 37
  ASSERT_OK(league->AddAnchor(Info(0, "bot"), "", Rating{24, 1}).status());
  ASSERT_OK(league->Register(Info(3), "3", Rating{24, 1}).status());  // 21
  ASSERT_OK(league->Register(Info(4), "4", Rating{25, 8}).status());  // 1
  EXPECT_THAT(Ids(league->Leaderboard()), ElementsAre(1, 0, 2, 3, 4));
}

TEST(LeagueTest, SamplingUsesThePoolPayoffAndRatings) {
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(NewFolder(), Options()));
  SamplerConfig config;
  config.mixture = {{0.5, SamplingMode::kPfspHard, Subset::kAll, 0.5},
                    {0.5, SamplingMode::kTrueSkillQuality, Subset::kAll, 0.5}};
  std::mt19937_64 rng(1);
  EXPECT_THAT(league->SampleOpponent(config, Requester{}, rng),
              StatusIs(absl::StatusCode::kInvalidArgument));
  for (int v = 0; v < 4; ++v) {
    ASSERT_OK(league->Register(Info(v), BlobFor(v), Rating{20.0 + 3 * v, 2})
                  .status());
  }
  ASSERT_OK(league->AddAnchor(Info(0, "bot"), "", Rating{22, 1}).status());
  for (int i = 0; i < 5; ++i) {
    ASSERT_OK(league->ReportResult(3, i % 3, Outcome::kWin));
  }
  ASSERT_OK(league->ReportResult(3, 4, Outcome::kLoss));

  // Same draws as the free function over Candidates().
  std::mt19937_64 rng_a(42), rng_b(42);
  const std::vector<PoolEntry> candidates = league->Candidates();
  ASSERT_EQ(candidates.size(), 5u);
  EXPECT_TRUE(candidates[4].anchor);
  const Requester requester{3, league->Get(3)->rating};
  for (int i = 0; i < 200; ++i) {
    ASSERT_OK_AND_ASSIGN(SampledOpponent got,
                         league->SampleOpponentFor(config, 3, rng_a));
    ASSERT_OK_AND_ASSIGN(
        SampleResult want,
        SampleOpponent(config, candidates, requester, league->payoff(),
                       league->config().trueskill, rng_b));
    EXPECT_EQ(got.entry.id, want.id);
    EXPECT_EQ(got.component, want.component);
    EXPECT_NE(got.entry.id, 3);  // exclude_requester
  }
  // Without anchors the bot is never drawn.
  for (int i = 0; i < 100; ++i) {
    ASSERT_OK_AND_ASSIGN(
        SampledOpponent got,
        league->SampleOpponentFor(config, 3, rng_a, /*include_anchors=*/false));
    EXPECT_NE(got.entry.id, 4);
  }
  EXPECT_EQ(league->Candidates(false).size(), 4u);
  EXPECT_THAT(league->SampleOpponentFor(config, 77, rng_a),
              StatusIs(absl::StatusCode::kNotFound));
  // A requester outside the pool (e.g. the learner's live policy).
  ASSERT_OK(league->SampleOpponent(config, Requester{1000, Rating{}}, rng_a)
                .status());
}

// ---------------------------------------------------------------------------
// Durability.
// ---------------------------------------------------------------------------

// Builds a league with entries, an anchor, evictions and reports.
void Populate(League& league) {
  ASSERT_OK(league.AddAnchor(Info(0, "bot"), "bot", Rating{15, 0.5}).status());
  for (int v = 0; v < 6; ++v) {
    ASSERT_OK_AND_ASSIGN(int64_t id, league.Register(Info(v), BlobFor(v)));
    ASSERT_OK(
        league.ReportResult(id, 0, v % 2 ? Outcome::kWin : Outcome::kDraw));
    if (league.Get(id - 1).ok() && id > 1) {
      ASSERT_OK(league.ReportResult(id - 1, id, Outcome::kLoss));
    }
  }
}

TEST(LeagueTest, RestartServesTheSamePool) {
  const std::string folder = NewFolder();
  const OpenOptions options = Options(4, Eviction::kLowestRating);
  std::string index;
  std::vector<Entry> entries;
  PayoffSnapshot payoff;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
    Populate(*league);
    league->CountRejectedRequest();  // stored with the next write
    const std::vector<Entry> now = league->List();
    ASSERT_OK(league->ReportResult(now[1].id, now[2].id, Outcome::kWin));
    index = league->SerializeIndex();
    entries = league->List();
    payoff = league->payoff().Snapshot();
    // The last report is in the journal, not (yet) in the index.
    EXPECT_NE(ReadText(folder + "/index.json"), index);
    EXPECT_GT(league->journal_bytes(), 0);
    // A second League cannot open the folder while this one has it.
    EXPECT_THAT(
        League::Open(folder, options),
        StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("LOCK")));
  }
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  EXPECT_EQ(league->SerializeIndex(), index);
  EXPECT_EQ(league->List(), entries);
  EXPECT_EQ(league->counters().requests_rejected, 1);
  const PayoffSnapshot reopened = league->payoff().Snapshot();
  ASSERT_EQ(reopened.rows.size(), payoff.rows.size());
  for (size_t i = 0; i < payoff.rows.size(); ++i) {
    EXPECT_EQ(reopened.rows[i].wins, payoff.rows[i].wins);
    EXPECT_EQ(reopened.rows[i].draws, payoff.rows[i].draws);
    EXPECT_EQ(reopened.rows[i].losses, payoff.rows[i].losses);
  }
  EXPECT_OK(league->VerifyBlobs());
  // The id sequence continues.
  const int64_t next = league->next_id();
  EXPECT_EQ(next, 7);
  ASSERT_OK_AND_ASSIGN(int64_t id, league->Register(Info(100), "new"));
  EXPECT_EQ(id, next);
  // Ratings keep evolving the same way as without the restart.
  ASSERT_OK(league->ReportResult(id, 0, Outcome::kWin));
}

TEST(LeagueTest, IndexRoundTripsAwkwardStringsAndDoubles) {
  const std::string folder = NewFolder();
  std::string index;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
    CheckpointInfo quotes = Info(1, R"(a "quoted" \ player)");
    quotes.config_hash = R"(","body_crc32":"x)";
    // Doubles without a short exact form (within the rating bounds).
    ASSERT_OK(league->Register(quotes, "q", Rating{-0.0, 0.1 + 0.2}).status());
    ASSERT_OK(
        league->Register(Info(2), "r", Rating{25 + 1e-14, 1e-1 / 3}).status());
    ASSERT_OK(league->Register(Info(3), "s", Rating{0.1, 1.0 / 3}).status());
    ASSERT_OK(league->AddAnchor(Info(4), "t", Rating{-25, 800.0 / 3}).status());
    index = league->SerializeIndex();
    // Valid JSON that nlohmann reads back to the same values.
    const Json parsed = Json::parse(index);
    EXPECT_EQ(parsed["body"]["entries"][0]["player_id"],
              R"(a "quoted" \ player)");
    EXPECT_TRUE(parsed["body"]["entries"][0]["mu"].is_number_float());
    EXPECT_EQ(parsed["body"]["entries"][2]["sigma"].get<double>(), 1.0 / 3);
  }
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  EXPECT_EQ(league->SerializeIndex(), index);
  ASSERT_OK_AND_ASSIGN(Entry e, league->Get(0));
  EXPECT_EQ(e.config_hash, R"(","body_crc32":"x)");
  EXPECT_TRUE(std::signbit(e.rating.mu));
  EXPECT_EQ(e.rating.sigma, 0.1 + 0.2);
  EXPECT_EQ(league->Get(1)->rating.mu, 25 + 1e-14);
  EXPECT_EQ(league->Get(1)->rating.sigma, 1e-1 / 3);
  EXPECT_EQ(league->Get(3)->rating.sigma, 800.0 / 3);
}

TEST(LeagueTest, OpenChecksTheConfigAndCreateIfMissing) {
  const std::string folder = NewFolder();
  OpenOptions no_create = Options();
  no_create.create_if_missing = false;
  EXPECT_THAT(League::Open(folder, no_create),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("no league")));
  EXPECT_FALSE(fs::exists(folder));
  {
    ASSERT_OK_AND_ASSIGN(auto league,
                         League::Open(folder, Options(5, Eviction::kFifo)));
    ASSERT_OK(league->Register(Info(0), "x").status());
  }
  EXPECT_THAT(League::Open(folder, Options(6, Eviction::kLowestRating)),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       AllOf(HasSubstr("pool_limit 5 (stored) vs 6"),
                             HasSubstr("eviction fifo (stored) vs "
                                       "lowest_rating"))));
  OpenOptions stored = Options(6);
  stored.use_stored_config = true;
  stored.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, stored));
  EXPECT_EQ(league->config().pool_limit, 5);
  EXPECT_EQ(league->size(), 1u);
}

TEST(LeagueTest, CorruptIndexIsAClearError) {
  const std::string folder = NewFolder();
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options(10)));
    Populate(*league);
    ASSERT_OK(league->Compact());  // the index alone holds the state
    ExpectOnlyAnEmptyJournal(*league);
  }
  const std::string path = folder + "/index.json";
  const std::string good = ReadText(path);
  auto expect_open = [&](absl::StatusCode code, const std::string& substr) {
    EXPECT_THAT(League::Open(folder, Options(10)),
                StatusIs(code, HasSubstr(substr)));
    WriteText(path, good);
  };
  WriteText(path, good.substr(0, good.size() / 2));
  expect_open(absl::StatusCode::kDataLoss, "not valid JSON");
  WriteText(path, "");
  expect_open(absl::StatusCode::kDataLoss, "not valid JSON");
  WriteText(path, std::string("\x00\x01garbage", 9));
  expect_open(absl::StatusCode::kDataLoss, "not valid JSON");
  WriteText(path, "{\"format\": 1e999}");
  expect_open(absl::StatusCode::kDataLoss, "not valid JSON");
  WriteText(path, std::string(100000, '[') + std::string(100000, ']'));
  expect_open(absl::StatusCode::kDataLoss, "expected an object");
  WriteText(path, "[1, 2]");
  expect_open(absl::StatusCode::kDataLoss, "expected an object");
  WriteText(path, "{}");
  expect_open(absl::StatusCode::kDataLoss, "missing field \"format\"");
  // A changed digit: valid JSON, wrong checksum.
  std::string flipped = good;
  const size_t pos = flipped.find("\"games\":") + 8;
  flipped[pos] = flipped[pos] == '1' ? '2' : '1';
  WriteText(path, flipped);
  expect_open(absl::StatusCode::kDataLoss, "checksum");

  // Valid checksums over bad content.
  auto edit = [&](const std::function<void(Json&)>& f, const std::string& s,
                  absl::StatusCode code = absl::StatusCode::kDataLoss) {
    EditBody(folder, f);
    expect_open(code, s);
  };
  edit([](Json& b) { b["entries"][1]["games"] = -1; },
       "body.entries[1].games: must be >= 0");
  edit([](Json& b) { b["entries"][0].erase("mu"); },
       "body.entries[0]: missing field \"mu\"");
  edit([](Json& b) { b["entries"][0]["sigma"] = 0.0; }, "sigma");
  // Ratings TrueSkill cannot hold (sigma^-2 overflows): no report could
  // ever update them.
  edit(
      [](Json& b) {
        b["entries"][0]["mu"] = 1e308;
        b["entries"][0]["sigma"] = 1e-308;
      },
      "body.entries[0]: rating (1e+308, 1e-308)");
  edit([](Json& b) { b["entries"][1]["sigma"] = 1e-200; },
       "body.entries[1]: rating");
  edit([](Json& b) { b["entries"][1]["sigma"] = 1e200; },
       "body.entries[1]: rating");
  edit([](Json& b) { b["entries"][0]["mu"] = "25"; },
       "body.entries[0].mu: expected a number");
  edit([](Json& b) { b["entries"][0]["anchor"] = 1; },
       "expected true or false");
  edit([](Json& b) { b["entries"][2]["id"] = 0; }, "strictly increasing");
  edit([](Json& b) { b["entries"][2]["id"] = 1.5; }, "expected an integer");
  edit([](Json& b) { b["next_id"] = 3; }, "< next_id");
  edit([](Json& b) { b["entries"][1]["blob_sha256"] = "abc"; },
       "64 lower-case hex");
  edit([](Json& b) { b["entries"][1]["player_id"] = ""; }, "player_id");
  edit([](Json& b) { b["entries"][2]["policy_version"] = 0; },
       "duplicate player_id");
  edit([](Json& b) { b["entries"] = Json::object(); }, "expected an array");
  edit([](Json& b) { b["payoff"]["rows"][0][1] = 999; },
       "unknown entry id 999");
  edit([](Json& b) { b["payoff"]["rows"][0][2] = -1.0; },
       "must be finite and >= 0");
  edit(
      [](Json& b) {
        b["payoff"]["rows"][0] = Json::array({1, 2});
      },
      "expected [a, b, wins, draws, losses]");
  edit([](Json& b) { b["payoff"]["rows"].push_back(b["payoff"]["rows"][0]); },
       "more than once");
  edit([](Json& b) { b["payoff"]["decay"] = 0.5; }, "differs from config");
  edit([](Json& b) { b["config"]["eviction"] = "random"; },
       "body.config.eviction: unknown eviction");
  edit([](Json& b) { b["config"]["pool_limit"] = 2; }, "exceed pool_limit 2");
  edit([](Json& b) { b["counters"]["evicted"] = -3; }, "counters.evicted");
  edit([](Json& b) { b["config"]["trueskill"]["beta"] = -1.0; }, "TrueSkill");
  edit([](Json& b) { b.erase("journal_generation"); },
       "body: missing field \"journal_generation\"");
  edit([](Json& b) { b["journal_generation"] = -1; },
       "body.journal_generation: must be >= 0");
  edit([](Json& b) { b["entries"][3]["blob_size"] = 1; },
       "blob of entry 3 (main v2) has " + std::to_string(BlobFor(2).size()) +
           " bytes, the index says 1");

  // A newer format version.
  Json index = Json::parse(good);
  index["version"] = 4;
  WriteText(path, index.dump());
  expect_open(absl::StatusCode::kFailedPrecondition, "format version 4");
  index["version"] = 0;
  WriteText(path, index.dump());
  expect_open(absl::StatusCode::kFailedPrecondition, "format version 0");
  // Version 1 has no journal generation.
  SetIndexVersion(folder, 1);
  EditBody(folder, [](Json& b) { b["journal_generation"] = 0; });
  expect_open(absl::StatusCode::kDataLoss, "not part of format version 1");

  // And the good file still opens.
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options(10)));
  EXPECT_EQ(league->SerializeIndex(), good);
}

TEST(LeagueTest, MissingOrCorruptBlobs) {
  const std::string folder = NewFolder();
  std::string sha1;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
    Populate(*league);
    sha1 = league->Get(1)->blob_sha256;
  }
  const std::string blob_path = folder + "/blobs/" + sha1;
  const std::string good = ReadText(blob_path);

  fs::remove(blob_path);
  EXPECT_THAT(League::Open(folder, Options()),
              StatusIs(absl::StatusCode::kDataLoss,
                       AllOf(HasSubstr("blob of entry 1 (main v0) is missing"),
                             HasSubstr(sha1))));
  WriteText(blob_path, good.substr(1));
  EXPECT_THAT(
      League::Open(folder, Options()),
      StatusIs(absl::StatusCode::kDataLoss,
               HasSubstr("the index says " + std::to_string(good.size()))));
  // Same size, other bytes: found on read (Open only checks sizes).
  std::string bad = good;
  bad[3] ^= 1;
  WriteText(blob_path, bad);
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  EXPECT_THAT(league->ReadBlob(1),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("SHA-256")));
  EXPECT_THAT(league->VerifyBlobs(), StatusIs(absl::StatusCode::kDataLoss));
  ASSERT_OK(league->ReadBlob(2).status());
  // Deleted under a running league.
  fs::remove(blob_path);
  EXPECT_THAT(league->ReadBlob(1),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("missing")));
}

TEST(LeagueTest, BlobsWithoutAnIndexAreNotOverwritten) {
  const std::string folder = NewFolder();
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
    Populate(*league);
  }
  const size_t blobs = BlobFiles(folder).size();
  fs::remove(folder + "/index.json");
  EXPECT_THAT(League::Open(folder, Options()),
              StatusIs(absl::StatusCode::kDataLoss,
                       HasSubstr("refusing to start an empty league")));
  EXPECT_EQ(BlobFiles(folder).size(), blobs);
}

TEST(LeagueTest, LeftoverTempFilesAndOrphanBlobsAreRemoved) {
  const std::string folder = NewFolder();
  std::string index;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
    Populate(*league);
    index = league->SerializeIndex();
  }
  const std::vector<std::string> blobs = BlobFiles(folder);
  WriteText(folder + "/index.json.tmp", "{\"half");
  WriteText(folder + "/blobs/" + Sha256Hex("orphan"), "orphan");
  WriteText(folder + "/blobs/" + Sha256Hex("partial") + ".tmp", "part");
  WriteText(folder + "/blobs/README", "not ours");
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  EXPECT_EQ(league->SerializeIndex(), index);
  EXPECT_FALSE(fs::exists(folder + "/index.json.tmp"));
  std::vector<std::string> want = blobs;
  want.push_back("README");  // other files are left alone
  std::sort(want.begin(), want.end());
  EXPECT_EQ(BlobFiles(folder), want);
  // A leftover temp file without an index: a fresh league.
  const std::string fresh = NewFolder("_fresh");
  fs::create_directories(fresh + "/blobs");
  WriteText(fresh + "/index.json.tmp", "{");
  ASSERT_OK_AND_ASSIGN(auto empty, League::Open(fresh, Options()));
  EXPECT_EQ(empty->size(), 0u);
  EXPECT_FALSE(fs::exists(fresh + "/index.json.tmp"));
}

TEST(LeagueTest, InjectedWriteFailuresLeaveMemoryEqualToDisk) {
  const std::string folder = NewFolder();
  FaultyFs faulty;
  OpenOptions options = Options(3);
  options.fs = &faulty;
  // No journal: reports rewrite the index too (journal faults: see
  // JournalFailuresLeaveMemoryUnchanged).
  options.journal_compact_bytes = 0;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  Populate(*league);  // full: the next Register evicts
  const std::string index_path = folder + "/index.json";

  // Each mutation fails once at the index or the blob write; memory and disk
  // stay at the old state; the retry succeeds.
  int version = 100;
  auto check = [&](const char* name, const std::string& suffix,
                   const std::function<absl::Status()>& mutate) {
    SCOPED_TRACE(name);
    const std::string before = league->SerializeIndex();
    ASSERT_EQ(ReadText(index_path), before);
    const std::vector<Entry> entries = league->List();
    const LeagueCounters counters = league->counters();
    faulty.FailNextWrite(suffix);
    const absl::Status failed = mutate();
    EXPECT_FALSE(failed.ok());
    EXPECT_THAT(failed.message(), HasSubstr("injected"));
    EXPECT_EQ(league->SerializeIndex(), before);
    EXPECT_EQ(ReadText(index_path), before);
    EXPECT_EQ(league->List(), entries);
    EXPECT_EQ(league->counters(), counters);
    EXPECT_OK(league->VerifyBlobs());
    ASSERT_OK(mutate());
    EXPECT_NE(league->SerializeIndex(), before);
    EXPECT_EQ(ReadText(index_path), league->SerializeIndex());
  };
  const std::string new_blob = "a new blob";
  check("register: blob write", Sha256Hex(new_blob),
        [&] { return league->Register(Info(version), new_blob).status(); });
  ++version;
  check("register with eviction: index write", "index.json", [&] {
    return league->Register(Info(version), BlobFor(version)).status();
  });
  check("anchor", "index.json", [&] {
    return league->AddAnchor(Info(1, "bot"), "", Rating{1, 1}).status();
  });
  check("report", "index.json", [&] {
    return league->ReportResult(0, league->next_id() - 2, Outcome::kWin);
  });
  check("batch", "index.json", [&]() -> absl::Status {
    const int64_t last = league->next_id() - 2;
    absl::StatusOr<std::vector<absl::Status>> s = league->ReportResults(
        {{last, 0, Outcome::kDraw}, {last, 99, Outcome::kDraw}});
    return s.status();
  });
  check("remove", "index.json",
        [&] { return league->Remove(league->List().front().id); });

  // A failed blob delete after an eviction leaves an orphan that the next
  // Open removes.
  faulty.FailDeletes(true);
  ++version;
  ASSERT_OK(league->Register(Info(version), BlobFor(version)).status());
  faulty.FailDeletes(false);
  EXPECT_GT(BlobFiles(folder).size(), league->size());

  // An error after the rename: memory keeps the old state, the disk may
  // hold the new one; the next write converges.
  const std::string before = league->SerializeIndex();
  const int64_t x = league->List().front().id;
  const int64_t y = league->List().back().id;
  faulty.FailNextWrite("index.json", /*after_rename=*/true);
  EXPECT_THAT(league->ReportResult(x, y, Outcome::kWin),
              StatusIs(absl::StatusCode::kUnavailable));
  EXPECT_EQ(league->SerializeIndex(), before);
  EXPECT_NE(ReadText(index_path), before);
  ASSERT_OK(league->ReportResult(x, y, Outcome::kLoss));
  const std::string final_index = league->SerializeIndex();
  EXPECT_EQ(ReadText(index_path), final_index);
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
  EXPECT_EQ(league->SerializeIndex(), final_index);
  EXPECT_OK(league->VerifyBlobs());
  std::vector<std::string> referenced;
  for (const Entry& e : league->List()) referenced.push_back(e.blob_sha256);
  std::sort(referenced.begin(), referenced.end());
  referenced.erase(std::unique(referenced.begin(), referenced.end()),
                   referenced.end());
  EXPECT_EQ(BlobFiles(folder), referenced);
}

TEST(LeagueTest, FailedCreationWritesNothing) {
  FaultyFs faulty;
  OpenOptions options = Options();
  options.fs = &faulty;
  const std::string folder = NewFolder();
  faulty.FailNextWrite("index.json");
  EXPECT_THAT(League::Open(folder, options),
              StatusIs(absl::StatusCode::kResourceExhausted));
  EXPECT_FALSE(fs::exists(folder + "/index.json"));
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  EXPECT_EQ(league->size(), 0u);
}

// ---------------------------------------------------------------------------
// The journal.
// ---------------------------------------------------------------------------

const int64_t kDefaultCompact = OpenOptions().journal_compact_bytes;
constexpr int64_t kSmallCompact = 64;

OpenOptions JournalOptions(int64_t journal_compact_bytes,
                           util::FileSystem* fs = nullptr) {
  OpenOptions options = Options();
  options.journal_compact_bytes = journal_compact_bytes;
  options.fs = fs;
  return options;
}

// Everything a reopened league must reproduce bit for bit.
struct LeagueSnapshot {
  std::string index;
  std::vector<Entry> entries;
  PayoffSnapshot payoff;
  LeagueCounters counters;
  int64_t next_id = 0;
};

LeagueSnapshot SnapshotOf(const League& league) {
  return {league.SerializeIndex(), league.List(), league.payoff().Snapshot(),
          league.counters(), league.next_id()};
}

void ExpectSameLeague(const League& league, const LeagueSnapshot& want) {
  EXPECT_EQ(league.SerializeIndex(), want.index);
  EXPECT_EQ(league.List(), want.entries);
  EXPECT_EQ(league.counters(), want.counters);
  EXPECT_EQ(league.next_id(), want.next_id);
  const PayoffSnapshot got = league.payoff().Snapshot();
  ASSERT_EQ(got.rows.size(), want.payoff.rows.size());
  for (size_t i = 0; i < got.rows.size(); ++i) {
    EXPECT_EQ(got.rows[i].a, want.payoff.rows[i].a);
    EXPECT_EQ(got.rows[i].b, want.payoff.rows[i].b);
    EXPECT_EQ(got.rows[i].wins, want.payoff.rows[i].wins);
    EXPECT_EQ(got.rows[i].draws, want.payoff.rows[i].draws);
    EXPECT_EQ(got.rows[i].losses, want.payoff.rows[i].losses);
  }
}

TEST(LeagueJournalTest, ReportsSurviveReopenWithAndWithoutCompaction) {
  std::map<int64_t, std::string> states;  // StateOf by compaction setting
  for (const int64_t compact : {int64_t{0}, int64_t{150}, kDefaultCompact}) {
    SCOPED_TRACE(absl::StrCat("journal_compact_bytes ", compact));
    const std::string folder = NewFolder(absl::StrCat("_", compact));
    FaultyFs counting;  // no faults: counts writes
    const OpenOptions options = JournalOptions(compact, &counting);
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
    ASSERT_OK(league->AddAnchor(Info(0, "bot"), "bot", Rating{20, 1}).status());
    for (int v = 0; v < 6; ++v) {
      ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
    }
    const int64_t generation = league->journal_generation();
    const int index_writes = counting.index_writes();
    const int appends = counting.appends();
    std::mt19937_64 rng(5);
    int stored_batches = 0;
    for (int i = 0; i < 200; ++i) {
      std::vector<Report> batch;
      const int n = i % 4 == 0 ? 1 + static_cast<int>(rng() % 5) : 1;
      for (int k = 0; k < n; ++k) {
        // Ids 0..7: 7 is unknown, a == b happens: some are rejected.
        batch.push_back({static_cast<int64_t>(rng() % 8),
                         static_cast<int64_t>(rng() % 8),
                         static_cast<Outcome>(rng() % 3)});
      }
      if (i % 13 == 0) league->CountRejectedRequest();
      ASSERT_OK_AND_ASSIGN(std::vector<absl::Status> statuses,
                           league->ReportResults(batch));
      bool any = false;
      for (const absl::Status& status : statuses) any |= status.ok();
      stored_batches += any;
    }
    // Rejections after the last stored batch are only in memory: store
    // them.
    ASSERT_OK(league->ReportResult(1, 2, Outcome::kWin));
    ++stored_batches;
    EXPECT_GT(league->counters().reports_rejected, 20);
    EXPECT_GT(league->counters().games_reported, 150);
    const LeagueSnapshot live = SnapshotOf(*league);
    if (compact == 0) {
      // Today's behaviour: an index write per stored batch, no journal.
      EXPECT_EQ(counting.index_writes(), index_writes + stored_batches);
      EXPECT_EQ(counting.appends(), appends);
      ExpectOnlyAnEmptyJournal(*league);
      EXPECT_EQ(ReadText(folder + "/index.json"), live.index);
    } else if (compact == kDefaultCompact) {
      // One append per stored batch, no index write, one generation.
      EXPECT_EQ(counting.appends(), appends + stored_batches);
      EXPECT_EQ(counting.index_writes(), index_writes);
      EXPECT_EQ(league->journal_generation(), generation);
      EXPECT_EQ(static_cast<int64_t>(fs::file_size(league->JournalPath())),
                league->journal_bytes());
    } else {
      // Compacted many times; only the current journal is left.
      EXPECT_EQ(counting.appends(), appends + stored_batches);
      EXPECT_GT(counting.index_writes(), index_writes + 10);
      EXPECT_GT(league->journal_generation(), generation + 10);
      EXPECT_LT(league->journal_bytes(), 150);
      for (const std::string& name : JournalFiles(folder)) {
        EXPECT_EQ(folder + "/" + name, league->JournalPath());
      }
    }
    league.reset();
    ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
    ExpectSameLeague(*league, live);
    EXPECT_OK(league->VerifyBlobs());
    states[compact] = StateOf(live.index);
    // It goes on from there, and reopens again.
    ASSERT_OK(league->ReportResult(1, 2, Outcome::kDraw));
    const LeagueSnapshot more = SnapshotOf(*league);
    league.reset();
    ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
    ExpectSameLeague(*league, more);
  }
  // The journal changes how, not what.
  EXPECT_EQ(states[0], states[150]);
  EXPECT_EQ(states[0], states[kDefaultCompact]);
}

TEST(LeagueJournalTest, CompactionStartsANewGenerationAndDeletesTheOldJournal) {
  const std::string folder = NewFolder();
  const OpenOptions options = JournalOptions(200);
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  EXPECT_EQ(league->journal_generation(), 0);
  for (int v = 0; v < 3; ++v) {
    ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
  }
  // Each full write starts a generation and creates its (empty) journal
  // first; the old one is deleted.
  EXPECT_EQ(league->journal_generation(), 3);
  EXPECT_EQ(league->JournalPath(), folder + "/journal.3");
  ExpectOnlyAnEmptyJournal(*league);
  const std::string index = ReadText(folder + "/index.json");
  EXPECT_EQ(index, league->SerializeIndex());
  // 49 bytes a report: four stay in the journal...
  for (int i = 0; i < 4; ++i) {
    ASSERT_OK(league->ReportResult(i % 3, (i + 1) % 3, Outcome::kWin));
    EXPECT_EQ(league->journal_bytes(), 49 * (i + 1));
    EXPECT_EQ(fs::file_size(folder + "/journal.3"), 49u * (i + 1));
    EXPECT_EQ(ReadText(folder + "/index.json"), index);
    EXPECT_EQ(league->journal_generation(), 3);
  }
  // ... the fifth reaches 200 bytes: the index is rewritten, journal.3 goes.
  ASSERT_OK(league->ReportResult(2, 0, Outcome::kLoss));
  EXPECT_EQ(league->journal_generation(), 4);
  EXPECT_EQ(league->journal_bytes(), 0);
  ExpectOnlyAnEmptyJournal(*league);
  EXPECT_EQ(ReadText(folder + "/index.json"), league->SerializeIndex());
  EXPECT_EQ(Json::parse(
                ReadText(folder + "/index.json"))["body"]["journal_generation"],
            4);
  ASSERT_OK(league->ReportResult(0, 1, Outcome::kDraw));
  EXPECT_THAT(JournalFiles(folder), ElementsAre("journal.4"));
  // Compact() by hand.
  ASSERT_OK(league->Compact());
  EXPECT_EQ(league->journal_generation(), 5);
  ExpectOnlyAnEmptyJournal(*league);
  const std::string compacted = league->SerializeIndex();
  EXPECT_EQ(ReadText(folder + "/index.json"), compacted);
  // A Compact() of an empty journal is harmless.
  ASSERT_OK(league->Compact());
  EXPECT_EQ(league->journal_generation(), 6);
  EXPECT_EQ(StateOf(league->SerializeIndex()), StateOf(compacted));
  ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
  const LeagueSnapshot live = SnapshotOf(*league);
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
  ExpectSameLeague(*league, live);
  EXPECT_EQ(league->journal_generation(), 6);
  EXPECT_EQ(league->journal_bytes(), 49);
}

// A league in `folder` with three entries and three journaled reports;
// `states[i]` is the index after i reports (i = 0..3).
void JournalFixture(const std::string& folder,
                    std::vector<std::string>* states) {
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
  for (int v = 0; v < 3; ++v) {
    ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
  }
  EXPECT_THAT(league->ReportResult(0, 9, Outcome::kWin),
              StatusIs(absl::StatusCode::kNotFound));
  states->push_back(league->SerializeIndex());
  ASSERT_OK(league->ReportResult(0, 1, Outcome::kWin));
  states->push_back(league->SerializeIndex());
  ASSERT_OK(league->ReportResult(1, 2, Outcome::kDraw));
  states->push_back(league->SerializeIndex());
  league->CountRejectedRequest();
  ASSERT_OK(league->ReportResult(2, 0, Outcome::kLoss));
  states->push_back(league->SerializeIndex());
  EXPECT_EQ(league->journal_bytes(), 3 * 49);
  // The documented format, byte for byte.
  EXPECT_EQ(ReadText(league->JournalPath()),
            JournalRecord({{0, 1, 0}}, 1, 0) +
                JournalRecord({{1, 2, 1}}, 1, 0) +
                JournalRecord({{2, 0, 2}}, 1, 1));
}

// JournalFixture in a fresh folder, with its journal's path and bytes.
struct JournalCase {
  std::string folder;
  std::vector<std::string> states;
  std::string path;  // folder + "/journal.3"
  std::string good;  // its bytes
};

JournalCase NewJournalCase() {
  JournalCase c;
  c.folder = NewFolder();
  JournalFixture(c.folder, &c.states);
  if (::testing::Test::HasFatalFailure()) return c;
  c.path = c.folder + "/journal.3";
  c.good = ReadText(c.path);
  return c;
}

// OpenOptions that collect the league's log lines in `lines`.
OpenOptions LoggingOptions(std::vector<std::string>* lines) {
  OpenOptions options = Options();
  options.log = [lines](const std::string& line) { lines->push_back(line); };
  return options;
}

// Hardening item 3: a dropped tail is cut off as before, but logged (naming
// the file, the offset, the bytes and why) and counted in recovery().
TEST(LeagueJournalTest, TornTailIsTruncatedLoggedAndCounted) {
  const JournalCase j = NewJournalCase();
  ASSERT_FALSE(HasFatalFailure());
  ASSERT_EQ(j.good.size(), 3u * 49);
  const std::string next = JournalRecord({{0, 2, 0}}, 1, 1);  // never acked
  std::string header_only = JournalRecord({{0, 2, 0}}, 1, 1).substr(0, 12);
  header_only[4] = '\xe8';  // claims 1000 bytes
  header_only[5] = '\x03';
  std::string bad_crc = next;
  bad_crc[8] ^= 1;
  const std::vector<std::pair<std::string, std::string>> tails = {
      {"first half of a record", next.substr(0, 24)},
      {"all but its last byte", next.substr(0, next.size() - 1)},
      {"3 bytes of a header", next.substr(0, 3)},
      {"a header claiming 1000 bytes", header_only + "0123456789"},
      {"zeros", std::string(60, '\0')},
      {"garbage", "\x01\x02\x03\x04\x05"},
      {"a whole record with a bad CRC", bad_crc},
      {"a bad record, then a half one", bad_crc + next.substr(0, 20)},
  };
  for (const auto& [name, tail] : tails) {
    SCOPED_TRACE(name);
    WriteText(j.path, j.good + tail);
    std::vector<std::string> log;
    {
      ASSERT_OK_AND_ASSIGN(auto league,
                           League::Open(j.folder, LoggingOptions(&log)));
      EXPECT_EQ(league->SerializeIndex(), j.states[3]);
      EXPECT_EQ(league->journal_bytes(), static_cast<int64_t>(j.good.size()));
      EXPECT_EQ(league->recovery().torn_tails_dropped, 1);
      EXPECT_EQ(league->recovery().torn_tail_bytes_dropped,
                static_cast<int64_t>(tail.size()));
    }
    EXPECT_EQ(ReadText(j.path), j.good);  // cut off
    ASSERT_THAT(log, SizeIs(1));
    EXPECT_THAT(log[0], AllOf(HasSubstr(j.path), HasSubstr("dropped"),
                              HasSubstr(absl::StrCat(tail.size(), " bytes")),
                              HasSubstr("at offset 147")));
  }
  // Damage inside the last record alone looks the same: that report is
  // dropped (documented), and the log says the record was whole.
  std::string last_damaged = j.good;
  last_damaged[j.good.size() - 3] ^= 0x40;
  WriteText(j.path, last_damaged);
  std::vector<std::string> log;
  {
    ASSERT_OK_AND_ASSIGN(auto league,
                         League::Open(j.folder, LoggingOptions(&log)));
    EXPECT_EQ(league->SerializeIndex(), j.states[2]);
    EXPECT_EQ(league->recovery().torn_tail_bytes_dropped, 49);
  }
  EXPECT_EQ(ReadText(j.path), j.good.substr(0, 2 * 49));
  ASSERT_THAT(log, SizeIs(1));
  EXPECT_THAT(log[0], AllOf(HasSubstr("49 bytes at offset 98"),
                            HasSubstr("CRC-32"), HasSubstr("whole record")));
  // An intact journal: nothing logged, nothing counted.
  log.clear();
  WriteText(j.path, j.good);
  {
    ASSERT_OK_AND_ASSIGN(auto league,
                         League::Open(j.folder, LoggingOptions(&log)));
    EXPECT_EQ(league->recovery().torn_tails_dropped, 0);
    EXPECT_EQ(league->recovery().torn_tail_bytes_dropped, 0);
  }
  EXPECT_THAT(log, IsEmpty());
  // After a cut the journal goes on.
  WriteText(j.path, j.good + next.substr(0, 30));
  LeagueSnapshot live;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, Options()));
    ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
    live = SnapshotOf(*league);
  }
  EXPECT_EQ(ReadText(j.path), j.good + next);
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, Options()));
  ExpectSameLeague(*league, live);
}

TEST(LeagueJournalTest, TruncateFailureRestartsTheJournal) {
  const JournalCase j = NewJournalCase();
  ASSERT_FALSE(HasFatalFailure());
  WriteText(j.path, j.good + "torn");
  FaultyFs faulty;
  faulty.FailTruncate(true);
  const OpenOptions options = JournalOptions(kDefaultCompact, &faulty);
  LeagueSnapshot live;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, options));
    EXPECT_EQ(league->SerializeIndex(), j.states[3]);
    // Never appended after the torn tail: a full write instead.
    const int index_writes = faulty.index_writes();
    ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
    EXPECT_EQ(faulty.index_writes(), index_writes + 1);
    EXPECT_EQ(league->journal_generation(), 4);
    EXPECT_FALSE(fs::exists(j.path));
    ASSERT_OK(league->ReportResult(2, 1, Outcome::kWin));
    EXPECT_EQ(faulty.index_writes(), index_writes + 1);
    live = SnapshotOf(*league);
  }
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, options));
  ExpectSameLeague(*league, live);
}

TEST(LeagueJournalTest, CorruptJournalIsDataLoss) {
  const JournalCase j = NewJournalCase();
  ASSERT_FALSE(HasFatalFailure());
  auto expect_open = [&](const std::string& journal,
                         const std::vector<std::string>& substrs) {
    WriteText(j.path, journal);
    absl::StatusOr<std::unique_ptr<League>> league =
        League::Open(j.folder, Options());
    EXPECT_THAT(league,
                StatusIs(absl::StatusCode::kDataLoss, HasSubstr(j.path)));
    for (const std::string& substr : substrs) {
      EXPECT_THAT(league.status().message(), HasSubstr(substr));
    }
    EXPECT_EQ(ReadText(j.path), journal);  // left as it is
  };
  // A damaged record in the middle: not a torn write.
  std::string flipped = j.good;
  flipped[49 + 20] ^= 1;
  expect_open(flipped, {"at offset 49", "intact record at offset 98"});
  std::string length = j.good;
  length[4] = '\x7f';  // the first record's length now runs past the end
  expect_open(length, {"at offset 0", "intact record at offset 49"});
  std::string magic = j.good;
  magic[0] = 'X';
  expect_open(magic, {"at offset 0"});
  // Intact records that do not replay.
  const std::string at_end = absl::StrCat("at offset ", j.good.size());
  expect_open(j.good + JournalRecord({{0, 999, 0}}, 1, 1),
              {at_end, "no pool entry with id 999"});
  expect_open(j.good + JournalRecord({{1, 1, 0}}, 1, 1),
              {at_end, "against itself"});
  expect_open(j.good + JournalRecord({{0, 1, 7}}, 1, 1),
              {at_end, "unknown outcome byte 7"});
  expect_open(j.good + JournalRecord({{0, 1, 0}}, 0, 1),
              {at_end, "counters go backwards"});
  expect_open(j.good + JournalRecord({{0, 1, 0}}, 1, 1, /*count=*/2),
              {at_end, "expected"});
  expect_open(j.good + JournalRecord({}, 1, 1), {at_end, "without reports"});
  // A record replays in full or not at all: the second report fails.
  expect_open(j.good + JournalRecord({{0, 1, 0}, {0, 5, 0}}, 1, 1),
              {at_end, "report 1 (0 win against 5)"});
  // And the good journal still opens.
  WriteText(j.path, j.good);
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, Options()));
  EXPECT_EQ(league->SerializeIndex(), j.states[3]);
}

// Hardening item 3: journals of other generations are deleted only where
// the index holds their reports (or they hold none); a newer one with
// records is moved aside, never deleted, and both are logged and counted.
TEST(LeagueJournalTest, UnexpectedJournalsAreMovedAsideNotDeleted) {
  const JournalCase j = NewJournalCase();
  ASSERT_FALSE(HasFatalFailure());
  // An older generation (a crash between the index rename and its delete):
  // its reports are in the index. A newer, empty one (created for a full
  // write whose index write failed). A newer one with records: reports the
  // index does not hold (e.g. index.json restored from an old copy). Other
  // names are left alone.
  WriteText(j.folder + "/journal.2", j.good);
  WriteText(j.folder + "/journal.9", "");
  WriteText(j.folder + "/journal.8", j.good);
  WriteText(j.folder + "/journal.007", "not ours");
  WriteText(j.folder + "/journal.x", "not ours");
  std::vector<std::string> log;
  ASSERT_OK_AND_ASSIGN(auto league,
                       League::Open(j.folder, LoggingOptions(&log)));
  EXPECT_EQ(league->SerializeIndex(), j.states[3]);
  EXPECT_THAT(JournalFiles(j.folder),
              ElementsAre("journal.007", "journal.3", "journal.8.unexpected",
                          "journal.x"));
  EXPECT_EQ(ReadText(j.folder + "/journal.8.unexpected"), j.good);
  EXPECT_EQ(league->recovery().journals_moved_aside, 1);
  EXPECT_EQ(league->recovery().stale_journals_deleted, 1);
  EXPECT_EQ(league->recovery().empty_journals_deleted, 1);
  EXPECT_THAT(
      log, ElementsAre(
               AllOf(HasSubstr("journal.2"), HasSubstr("deleted")),
               AllOf(HasSubstr("journal.8"), HasSubstr("journal.8.unexpected"),
                     HasSubstr("147 bytes"), HasSubstr("index.json's is 3")),
               HasSubstr("journal.9")));
  // The next generation skips the numbers seen.
  ASSERT_OK(league->Compact());
  EXPECT_EQ(league->journal_generation(), 10);
  EXPECT_THAT(JournalFiles(j.folder),
              ElementsAre("journal.007", "journal.10", "journal.8.unexpected",
                          "journal.x"));
  league.reset();
  // Moved aside again under a free name; generations still never reused.
  WriteText(j.folder + "/journal.11", j.good);
  WriteText(j.folder + "/journal.11.unexpected", "an earlier one");
  ASSERT_OK_AND_ASSIGN(league, League::Open(j.folder, Options()));
  EXPECT_EQ(ReadText(j.folder + "/journal.11.unexpected-1"), j.good);
  EXPECT_EQ(ReadText(j.folder + "/journal.11.unexpected"), "an earlier one");
  ASSERT_OK(league->Compact());
  EXPECT_EQ(league->journal_generation(), 12);
  league.reset();

  // A journal without an index: the index was lost.
  const std::string lost = NewFolder("_lost");
  fs::create_directories(lost);
  WriteText(lost + "/journal.0", j.good);
  EXPECT_THAT(League::Open(lost, Options()),
              StatusIs(absl::StatusCode::kDataLoss,
                       AllOf(HasSubstr("journal.0"),
                             HasSubstr("refusing to start an empty league"))));
  EXPECT_EQ(ReadText(lost + "/journal.0"), j.good);
}

// Hardening item 3: the journal of the index's generation exists from the
// moment index.json names it (format version 3), so a missing one is lost
// reports, not "no reports yet": DataLoss that says how to go on.
TEST(LeagueJournalTest, AMissingJournalIsDataLoss) {
  const JournalCase j = NewJournalCase();
  ASSERT_FALSE(HasFatalFailure());
  const std::string index = ReadText(j.folder + "/index.json");
  fs::remove(j.path);  // three acknowledged reports
  EXPECT_THAT(League::Open(j.folder, Options()),
              StatusIs(absl::StatusCode::kDataLoss,
                       AllOf(HasSubstr(j.path), HasSubstr("missing"),
                             HasSubstr("create it empty"))));
  // Nothing changed on disk.
  EXPECT_FALSE(fs::exists(j.path));
  EXPECT_EQ(ReadText(j.folder + "/index.json"), index);
  // Accepting the loss: an empty journal opens the index as it is.
  WriteText(j.path, "");
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(j.folder, Options()));
  EXPECT_EQ(league->SerializeIndex(), index);
  EXPECT_EQ(league->counters().games_reported, 0);
  // A generation without reports yet has its (empty) journal too.
  ASSERT_OK(league->Compact());
  const std::string path = league->JournalPath();
  EXPECT_TRUE(fs::exists(path));
  EXPECT_EQ(fs::file_size(path), 0u);
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(j.folder, Options()));
  league.reset();
  fs::remove(path);
  EXPECT_THAT(League::Open(j.folder, Options()),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr(path)));
}

// Version 1 (no journal) and 2 (the journal created by the first report of
// its generation) indexes open, without their journal too, and the first
// mutation rewrites them as version 3.
TEST(LeagueJournalTest, OlderIndexVersionsAreUpgradedByTheFirstMutation) {
  for (const int version : {1, 2}) {
    SCOPED_TRACE(absl::StrCat("version ", version));
    const std::string folder = NewFolder(absl::StrCat("_v", version));
    std::string index;
    int64_t generation = 0;
    {
      ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, Options()));
      Populate(*league);
      ASSERT_OK(league->Compact());
      index = league->SerializeIndex();
      generation = league->journal_generation();
      // What such a build left after a full write: no journal.
      fs::remove(league->JournalPath());
    }
    SetIndexVersion(folder, version);
    FaultyFs counting;
    const OpenOptions options = JournalOptions(kDefaultCompact, &counting);
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
    EXPECT_EQ(league->journal_generation(), version == 1 ? 0 : generation);
    EXPECT_EQ(StateOf(league->SerializeIndex()), StateOf(index));
    // The first report is a full write (for version 1 before any journal
    // follows it) in a generation never used.
    const int index_writes = counting.index_writes();
    ASSERT_OK(league->ReportResult(1, 2, Outcome::kWin));
    EXPECT_EQ(counting.index_writes(), index_writes + 1);
    EXPECT_EQ(league->journal_generation(), version == 1 ? 1 : generation + 1);
    EXPECT_EQ(Json::parse(ReadText(folder + "/index.json"))["version"], 3);
    ExpectOnlyAnEmptyJournal(*league);
    ASSERT_OK(league->ReportResult(2, 1, Outcome::kWin));
    EXPECT_EQ(counting.index_writes(), index_writes + 1);
    EXPECT_EQ(league->journal_bytes(), 49);
    const LeagueSnapshot live = SnapshotOf(*league);
    league.reset();
    ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
    ExpectSameLeague(*league, live);
  }
}

TEST(LeagueJournalTest, JournalFailuresLeaveMemoryUnchanged) {
  using Fault = FaultyFs::JournalFault;
  for (const Fault fault : {Fault::kFailOpen, Fault::kFailAppend,
                            Fault::kPartialAppend, Fault::kFailSync}) {
    for (const bool crash : {false, true}) {
      SCOPED_TRACE(absl::StrCat("fault ", static_cast<int>(fault),
                                crash ? ", then a crash" : ""));
      const std::string folder =
          NewFolder(absl::StrCat("_", static_cast<int>(fault), "_", crash));
      FaultyFs faulty;
      const OpenOptions options = JournalOptions(kDefaultCompact, &faulty);
      ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
      for (int v = 0; v < 3; ++v) {
        ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
      }
      ASSERT_OK(league->ReportResult(0, 1, Outcome::kWin));
      ASSERT_OK(league->ReportResult(1, 2, Outcome::kDraw));
      // kFailOpen: on the first append of a new generation.
      if (fault == Fault::kFailOpen) {
        ASSERT_OK(league->Compact());
      }
      const LeagueSnapshot before = SnapshotOf(*league);
      const std::string journal = league->JournalPath();
      const int64_t generation = league->journal_generation();

      faulty.FailNextJournal(fault);
      const std::vector<Report> batch = {{2, 0, Outcome::kWin},
                                         {0, 0, Outcome::kWin}};
      absl::StatusOr<std::vector<absl::Status>> failed =
          league->ReportResults(batch);
      EXPECT_THAT(failed.status(),
                  StatusIs(::testing::_, HasSubstr("injected")));
      // Nothing applied, not even the rejection count.
      ExpectSameLeague(*league, before);

      if (crash) {
        // A crash right after the failure: the batch is there only if its
        // whole record reached the file ("outcome unknown").
        league.reset();
        ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
        if (fault == Fault::kFailSync) {
          EXPECT_EQ(league->counters().games_reported,
                    before.counters.games_reported + 1);
          EXPECT_EQ(league->counters().reports_rejected,
                    before.counters.reports_rejected + 1);
        } else {
          ExpectSameLeague(*league, before);
        }
        // And it goes on through the journal.
        const int appends = faulty.appends();
        ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
        EXPECT_EQ(faulty.appends(), appends + 1);
        const LeagueSnapshot live = SnapshotOf(*league);
        league.reset();
        ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
        ExpectSameLeague(*league, live);
        continue;
      }
      // The next report never appends after possible garbage: a full write
      // with a new generation, and the old journal goes.
      const int index_writes = faulty.index_writes();
      const int appends = faulty.appends();
      ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
      EXPECT_EQ(faulty.index_writes(), index_writes + 1);
      EXPECT_EQ(faulty.appends(), appends);
      EXPECT_GT(league->journal_generation(), generation);
      EXPECT_FALSE(fs::exists(journal));
      EXPECT_EQ(ReadText(folder + "/index.json"), league->SerializeIndex());
      // Then the journal again.
      ASSERT_OK(league->ReportResult(2, 1, Outcome::kLoss));
      EXPECT_EQ(faulty.index_writes(), index_writes + 1);
      EXPECT_EQ(faulty.appends(), appends + 1);
      // Exactly the acknowledged reports come back.
      const LeagueSnapshot live = SnapshotOf(*league);
      EXPECT_EQ(live.counters.games_reported,
                before.counters.games_reported + 2);
      league.reset();
      ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
      ExpectSameLeague(*league, live);
    }
  }
}

TEST(LeagueJournalTest, FailedIndexWritesRestartTheJournal) {
  const std::string folder = NewFolder();
  FaultyFs faulty;
  const OpenOptions options = JournalOptions(150, &faulty);
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  for (int v = 0; v < 3; ++v) {
    ASSERT_OK(league->Register(Info(v), BlobFor(v)).status());
  }
  ASSERT_OK(league->ReportResult(0, 1, Outcome::kWin));
  // A Register whose index write fails after the rename: the disk may hold
  // the new index (of a new generation) while memory keeps the old state.
  // A report appended to the old journal would be lost with that index.
  const LeagueSnapshot before = SnapshotOf(*league);
  faulty.FailNextWrite("index.json", /*after_rename=*/true);
  EXPECT_THAT(league->Register(Info(9), BlobFor(9)).status(),
              StatusIs(absl::StatusCode::kUnavailable));
  ExpectSameLeague(*league, before);
  int index_writes = faulty.index_writes();
  ASSERT_OK(league->ReportResult(1, 2, Outcome::kWin));
  EXPECT_EQ(faulty.index_writes(), index_writes + 1);
  LeagueSnapshot live = SnapshotOf(*league);
  EXPECT_EQ(ReadText(folder + "/index.json"), live.index);
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
  ExpectSameLeague(*league, live);

  // A failed compaction does not fail the report (its record is durable);
  // the next report does a full write.
  ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
  ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
  ASSERT_OK(league->ReportResult(0, 2, Outcome::kWin));
  EXPECT_EQ(league->journal_bytes(), 3 * 49);
  faulty.FailNextWrite("index.json");
  index_writes = faulty.index_writes();
  const int64_t generation = league->journal_generation();
  ASSERT_OK(league->ReportResult(0, 2, Outcome::kLoss));  // 147 -> 196 bytes
  EXPECT_EQ(faulty.index_writes(), index_writes + 1);
  EXPECT_EQ(league->journal_generation(), generation);
  live = SnapshotOf(*league);
  {
    // A crash now: the journal has it.
    league.reset();
    ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
    ExpectSameLeague(*league, live);
  }
  faulty.FailNextWrite("index.json");
  ASSERT_OK(league->ReportResult(0, 1, Outcome::kLoss));
  const int appends = faulty.appends();
  ASSERT_OK(league->ReportResult(1, 0, Outcome::kLoss));
  EXPECT_EQ(faulty.appends(), appends);  // a full write
  EXPECT_GT(league->journal_generation(), generation);
  live = SnapshotOf(*league);
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
  ExpectSameLeague(*league, live);
}

// ---------------------------------------------------------------------------
// kill -9.
// ---------------------------------------------------------------------------

// journal_compact_bytes: the default, or 64 so that the workload compacts
// often (a single report's record is 49 bytes, a batch of two 66).
OpenOptions KillOptions(int64_t journal_compact_bytes) {
  OpenOptions options = Options(5, Eviction::kLowestRating);
  options.journal_compact_bytes = journal_compact_bytes;
  return options;
}

// The i-th operation of the kill tests' workload: deterministic given the
// league's state and `rng`, so a replay reaches the same states. Mixes
// registrations (with evictions and repeated blobs), single and batched
// reports.
absl::Status WorkloadOp(League& league, int i, std::mt19937_64& rng) {
  if (i == 0) {
    return league.AddAnchor(Info(0, "bot"), "bot", Rating{20, 1}).status();
  }
  if (i % 3 == 1) {
    const int64_t content = static_cast<int64_t>(rng() % 8);
    std::string blob(4096 + 512 * content, static_cast<char>('a' + content));
    return league.Register(Info(i), blob).status();
  }
  const std::vector<Entry> entries = league.List();
  if (entries.size() < 2) return absl::OkStatus();
  const size_t a = rng() % entries.size();
  const size_t b = rng() % entries.size();
  const Outcome outcome = static_cast<Outcome>(rng() % 3);
  if (i % 7 == 0) {
    absl::StatusOr<std::vector<absl::Status>> s = league.ReportResults(
        {{entries[a].id, entries[(a + 1) % entries.size()].id, outcome},
         {entries[b].id, entries[(b + 1) % entries.size()].id, outcome}});
    return s.status();
  }
  if (a == b) return absl::OkStatus();
  return league.ReportResult(entries[a].id, entries[b].id, outcome);
}

constexpr uint64_t kWorkloadSeed = 123;

// Messages from the child on the pipe: an op index >= 0 after each
// acknowledged op, or one of these before it stops to be killed. "Written"
// means written for a kill -9 (page cache): the index renamed, or the
// journal record appended (before its fdatasync).
constexpr int32_t kPausedBeforeCommit = -1;  // this op is not written
constexpr int32_t kPausedAfterCommit = -2;   // this op is written
// The same, at a journal call (create, append, fdatasync).
constexpr int32_t kPausedInJournalBeforeCommit = -3;
constexpr int32_t kPausedInJournalAfterCommit = -4;

// In the child: the real file system, except that the `pause_at`-th
// mutating call (WriteFileAtomic, Delete, NewAppendFile, OpenAppendFile,
// Append, Sync; even = just before call pause_at / 2, odd = just after it)
// reports on `fd` and waits for the parent's SIGKILL.
class PausingFs : public ForwardingFs {
 public:
  PausingFs(int pause_at, int fd) : pause_at_(pause_at), fd_(fd) {}
  void StartOp() { committed_ = false; }

  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override {
    Point(false);
    absl::Status status = real_->WriteFileAtomic(path, data);
    if (status.ok() && EndsWith(path, "/index.json")) committed_ = true;
    Point(false);
    return status;
  }
  absl::Status Delete(const std::string& path) override {
    Point(false);
    absl::Status status = real_->Delete(path);
    Point(false);
    return status;
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> NewAppendFile(
      const std::string& path) override {
    Point(true);
    absl::StatusOr<std::unique_ptr<util::AppendFile>> file =
        Wrap(real_->NewAppendFile(path));
    Point(true);
    return file;
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> OpenAppendFile(
      const std::string& path) override {
    Point(true);
    absl::StatusOr<std::unique_ptr<util::AppendFile>> file =
        Wrap(real_->OpenAppendFile(path));
    Point(true);
    return file;
  }

 private:
  class File : public util::AppendFile {
   public:
    File(PausingFs* fs, std::unique_ptr<util::AppendFile> real)
        : fs_(fs), real_(std::move(real)) {}
    absl::Status Append(std::string_view data) override {
      fs_->Point(true);
      absl::Status status = real_->Append(data);
      if (status.ok()) fs_->committed_ = true;
      fs_->Point(true);
      return status;
    }
    absl::Status Sync() override {
      fs_->Point(true);
      absl::Status status = real_->Sync();
      fs_->Point(true);
      return status;
    }

   private:
    PausingFs* fs_;
    std::unique_ptr<util::AppendFile> real_;
  };

  absl::StatusOr<std::unique_ptr<util::AppendFile>> Wrap(
      absl::StatusOr<std::unique_ptr<util::AppendFile>> file) {
    if (!file.ok()) return file.status();
    return std::unique_ptr<util::AppendFile>(
        std::make_unique<File>(this, *std::move(file)));
  }

  void Point(bool journal) {
    if (points_++ != pause_at_) return;
    int32_t message = committed_ ? kPausedAfterCommit : kPausedBeforeCommit;
    if (journal) message -= 2;
    if (write(fd_, &message, sizeof(message)) != sizeof(message)) _exit(5);
    while (true) pause();  // until SIGKILL; not a sleep: no timing involved
  }

  int pause_at_;
  int fd_;
  int points_ = 0;
  bool committed_ = false;
};

// Child: opens a new league in `folder` and runs the workload, writing the
// index of each acknowledged op to `fd`; with pause_at >= 0 it stops at that
// file system call (PausingFs; the calls of Open itself do not count).
// Never returns.
[[noreturn]] void RunChild(const std::string& folder, int fd, int pause_at,
                           int64_t journal_compact_bytes) {
  PausingFs pausing(/*pause_at=*/-1, fd);
  OpenOptions options = KillOptions(journal_compact_bytes);
  options.fs = &pausing;
  absl::StatusOr<std::unique_ptr<League>> league =
      League::Open(folder, options);
  if (!league.ok()) _exit(2);
  pausing = PausingFs(pause_at, fd);
  std::mt19937_64 rng(kWorkloadSeed);
  for (int32_t i = 0; i < 100000; ++i) {
    pausing.StartOp();
    if (!WorkloadOp(**league, i, rng).ok()) _exit(3);
    if (write(fd, &i, sizeof(i)) != sizeof(i)) _exit(4);
  }
  _exit(0);
}

// The workload replayed in-process: index(i) is the index after op i.
class Replay {
 public:
  Replay(const std::string& folder, int64_t journal_compact_bytes) {
    absl::StatusOr<std::unique_ptr<League>> league =
        League::Open(folder, KillOptions(journal_compact_bytes));
    EXPECT_OK(league.status());
    if (league.ok()) league_ = *std::move(league);
  }
  const std::string& index(int32_t i) {
    while (league_ != nullptr && static_cast<int32_t>(indexes_.size()) <= i) {
      EXPECT_OK(WorkloadOp(*league_, static_cast<int>(indexes_.size()), rng_));
      indexes_.push_back(league_->SerializeIndex());
    }
    return indexes_.at(static_cast<size_t>(i));
  }

 private:
  std::unique_ptr<League> league_;
  std::mt19937_64 rng_{kWorkloadSeed};
  std::vector<std::string> indexes_;
};

struct KillResult {
  int32_t last_ack = -1;      // the last acknowledged op
  int32_t pause_message = 0;  // kPaused... if the child paused, else 0
  int temp_files = 0;         // *.tmp left behind before the reopen
  int64_t journal_bytes = 0;  // in journal files before the reopen
  std::string index;          // of the reopened league
};

// Forks a child on a fresh `folder` (RunChild), reads `acks` acks (or, with
// pause_at >= 0, everything up to the pause message), kills it with SIGKILL,
// collects the acks it still sent, reopens the folder and checks it.
void KillChild(const std::string& folder, int acks, int pause_at,
               int64_t journal_compact_bytes, KillResult* result) {
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(fds[0]);
    RunChild(folder, fds[1], pause_at, journal_compact_bytes);
  }
  close(fds[1]);
  int32_t& last = result->last_ack;
  bool read_failed = false;
  for (int n = 0; pause_at >= 0 || n < acks; ++n) {
    int32_t message = 0;
    if (read(fds[0], &message, sizeof(message)) != sizeof(message)) {
      read_failed = true;
      break;
    }
    if (message < 0) {
      result->pause_message = message;
      break;
    }
    EXPECT_EQ(message, last + 1);
    last = message;
  }
  // Killed right after an ack (inside its next op) or at its pause.
  EXPECT_EQ(kill(pid, SIGKILL), 0);
  int wstatus = 0;
  EXPECT_EQ(waitpid(pid, &wstatus, 0), pid);
  EXPECT_TRUE(WIFSIGNALED(wstatus) && WTERMSIG(wstatus) == SIGKILL)
      << "child exit status " << wstatus;
  ASSERT_FALSE(read_failed) << "the child stopped early";
  // Acks it sent before dying.
  int32_t message = 0;
  while (read(fds[0], &message, sizeof(message)) == sizeof(message)) {
    EXPECT_EQ(message, last + 1);
    last = message;
  }
  close(fds[0]);

  for (const std::string& name : BlobFiles(folder)) {
    if (!IsSha256Hex(name)) ++result->temp_files;
  }
  result->temp_files += fs::exists(folder + "/index.json.tmp");
  for (const std::string& name : JournalFiles(folder)) {
    result->journal_bytes +=
        static_cast<int64_t>(fs::file_size(folder + "/" + name));
  }
  OpenOptions options = KillOptions(journal_compact_bytes);
  options.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, options));
  result->index = league->SerializeIndex();
  EXPECT_OK(league->VerifyBlobs());
  for (const std::string& name : BlobFiles(folder)) {
    EXPECT_TRUE(IsSha256Hex(name)) << name;  // temp files are gone
  }
  EXPECT_FALSE(fs::exists(folder + "/index.json.tmp"));
  // At most the journal of the current generation is left.
  for (const std::string& name : JournalFiles(folder)) {
    EXPECT_EQ(folder + "/" + name, league->JournalPath());
  }
  // And the league goes on, reports included.
  ASSERT_OK_AND_ASSIGN(const int64_t id,
                       league->Register(Info(1000000), "after the crash"));
  if (league->size() > 1) {
    ASSERT_OK(
        league->ReportResult(id, league->List().front().id, Outcome::kWin));
  }
  const std::string after = league->SerializeIndex();
  league.reset();
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, options));
  EXPECT_EQ(league->SerializeIndex(), after);
}

TEST(LeagueKillTest, KillAtRandomMomentsLosesNothingAcknowledged) {
  for (const int64_t compact : {kDefaultCompact, kSmallCompact}) {
    SCOPED_TRACE(absl::StrCat("journal_compact_bytes ", compact));
    Replay replay(NewFolder(absl::StrCat("_replay_", compact)), compact);
    // How the kills fell (varies from run to run; recorded, not checked).
    int in_flight_persisted = 0;
    int temp_files = 0;
    int64_t journal_bytes = 0;
    for (int acks : {1, 2, 3, 5, 8, 13, 21, 34, 55, 89}) {
      SCOPED_TRACE(absl::StrCat("kill after ", acks, " acks"));
      KillResult result;
      KillChild(NewFolder(absl::StrCat("_", compact, "_", acks)), acks,
                /*pause_at=*/-1, compact, &result);
      ASSERT_FALSE(HasFatalFailure());
      ASSERT_GE(result.last_ack, acks - 1);
      // Every acknowledged op is there (reports through the journal too);
      // at most the op in flight on top. (The generation may differ when
      // the kill fell into a compaction.)
      const int32_t last = result.last_ack;
      const std::string state = StateOf(result.index);
      EXPECT_TRUE(state == StateOf(replay.index(last)) ||
                  state == StateOf(replay.index(last + 1)))
          << "last ack " << last;
      in_flight_persisted += state != StateOf(replay.index(last));
      temp_files += result.temp_files;
      journal_bytes += result.journal_bytes;
    }
    RecordProperty(absl::StrCat("in_flight_persisted_", compact),
                   in_flight_persisted);
    RecordProperty(absl::StrCat("temp_files_", compact), temp_files);
    RecordProperty(absl::StrCat("journal_bytes_", compact),
                   static_cast<int>(journal_bytes));
  }
}

TEST(LeagueKillTest, KillAtEveryWriteBoundaryLosesNothingAcknowledged) {
  // Just before and just after each of the first 60 blob / index writes,
  // deletes and journal calls (create, append, fdatasync): ops 0..~20
  // (registrations with evictions, reports, batches, compactions).
  Replay replay(NewFolder("_replay"), kSmallCompact);
  const std::string empty =
      League::Open(NewFolder("_empty"), KillOptions(kSmallCompact))
          .value()
          ->SerializeIndex();
  int after_commit = 0;
  int in_journal = 0;
  int journal_after_commit = 0;
  int last_op = 0;  // the op of the last pause
  for (int pause_at = 0; pause_at < 120; ++pause_at) {
    SCOPED_TRACE(absl::StrCat("kill at point ", pause_at));
    KillResult result;
    KillChild(NewFolder(absl::StrCat("_", pause_at)), 0, pause_at,
              kSmallCompact, &result);
    ASSERT_FALSE(HasFatalFailure());
    ASSERT_NE(result.pause_message, 0);
    const int32_t last = result.last_ack;
    last_op = last + 1;
    const bool journal = result.pause_message == kPausedInJournalBeforeCommit ||
                         result.pause_message == kPausedInJournalAfterCommit;
    in_journal += journal;
    // The generation may differ when the kill fell into a compaction (the
    // report is in the journal, the new index not yet written).
    const std::string state = StateOf(result.index);
    if (result.pause_message == kPausedAfterCommit ||
        result.pause_message == kPausedInJournalAfterCommit) {
      // Written but not yet acknowledged: the op is kept.
      ++after_commit;
      journal_after_commit += journal;
      EXPECT_EQ(state, StateOf(replay.index(last + 1))) << "last ack " << last;
    } else {
      EXPECT_EQ(state, StateOf(last < 0 ? empty : replay.index(last)))
          << "last ack " << last;
    }
  }
  RecordProperty("after_commit", after_commit);
  RecordProperty("in_journal", in_journal);
  RecordProperty("journal_after_commit", journal_after_commit);
  RecordProperty("last_op", last_op);
  EXPECT_GE(after_commit, 20);
  EXPECT_GE(in_journal, 20);
  EXPECT_GE(journal_after_commit, 10);
}

}  // namespace
}  // namespace luxrl::league
