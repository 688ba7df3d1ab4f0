// The league journal's record codec and file names (layout in
// league/FORMAT.md, "journal.<G>"): a record is
//   "LXJ1" | u32 n | u32 CRC-32 of (n's 4 bytes + payload) | payload (n bytes)
// holding one batch of accepted reports and the rejection counters after
// it. Encoding cannot fail; decoding checks everything and never crashes on
// arbitrary bytes. Pure functions, thread-safe.
#ifndef LUXRL_LEAGUE_JOURNAL_FORMAT_H_
#define LUXRL_LEAGUE_JOURNAL_FORMAT_H_

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "league/records.h"

namespace luxrl::league {

// The magic's bytes; as a little-endian u32 it is 0x314a584c.
inline constexpr std::string_view kJournalRecordMagic = "LXJ1";
inline constexpr size_t kJournalRecordHeaderBytes = 12;
// Largest payload a record may have (16 MiB).
inline constexpr size_t kMaxJournalPayloadBytes = size_t{16} << 20;

// A decoded record.
struct JournalRecord {
  int64_t reports_rejected = 0;
  int64_t requests_rejected = 0;
  std::vector<Report> reports;  // >= 1
};

// The payload length of a record with `reports` reports (20 + 17 each).
size_t JournalPayloadBytes(size_t reports);

// The whole record. CHECK-fails for no reports or a payload over
// kMaxJournalPayloadBytes.
std::string EncodeJournalRecord(int64_t reports_rejected,
                                int64_t requests_rejected,
                                const std::vector<Report>& reports);

// Whether an intact record starts at `pos` of `text`: a whole header with
// the magic, a length within the limit, the whole payload, a matching CRC.
// Then sets `payload` and `end` (the offset after the record).
bool IntactJournalRecordAt(std::string_view text, size_t pos,
                           std::string_view* payload, size_t* end);

// Why no intact record starts at `pos` of `text` (for the log), e.g. "3
// bytes, shorter than a record header". "an intact record" if one does.
std::string DescribeJournalRecordAt(std::string_view text, size_t pos);

// The offset of the first intact record that starts after `pos`; nullopt
// if there is none.
std::optional<size_t> NextIntactJournalRecord(std::string_view text,
                                              size_t pos);

// The payload of an intact record; DataLoss (without file or offset) for a
// layout the writer never produces.
absl::StatusOr<JournalRecord> DecodeJournalPayload(std::string_view payload);

// "journal.<generation>" (decimal).
std::string JournalFileName(int64_t generation);
// The generation of a file named journal.<G> (decimal, no leading zeros, at
// most 18 digits); nullopt for other names.
std::optional<int64_t> ParseJournalFileName(std::string_view name);

// A journal Open() moved aside (league/FORMAT.md, "Recovery"):
// journal.<G>.unexpected, or journal.<G>.unexpected-<k> (k >= 1) when that
// name was taken.
std::string MovedAsideJournalFileName(int64_t generation, int64_t k);
// The generation G of such a name; nullopt for other names.
std::optional<int64_t> ParseMovedAsideJournalFileName(std::string_view name);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_JOURNAL_FORMAT_H_
