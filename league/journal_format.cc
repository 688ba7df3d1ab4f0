#include "league/journal_format.h"

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "common/util/check.h"
#include "common/util/crc32.h"

namespace luxrl::league {
namespace {

constexpr uint32_t kRecordMagic = 0x314a584c;
static_assert(kRecordMagic == (uint32_t{'L'} | uint32_t{'X'} << 8 |
                               uint32_t{'J'} << 16 | uint32_t{'1'} << 24));
constexpr size_t kRecordFixedPayloadBytes = 20;  // two u64 + u32 count
constexpr size_t kRecordReportBytes = 17;        // i64 a, i64 b, u8 outcome
constexpr char kJournalPrefix[] = "journal.";

// Little-endian unsigned integers; GetLe's caller checks the bounds.
template <typename T>
void PutLe(std::string* out, T value) {
  for (size_t i = 0; i < sizeof(T); ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  }
}

template <typename T>
T GetLe(std::string_view text, size_t pos) {
  T value = 0;
  for (size_t i = 0; i < sizeof(T); ++i) {
    value |= static_cast<T>(static_cast<unsigned char>(text[pos + i]))
             << (8 * i);
  }
  return value;
}

// The record CRC: CRC-32 of the 4 length bytes, then the payload.
uint32_t RecordCrc(std::string_view length_bytes, std::string_view payload) {
  return util::Crc32Extend(util::Crc32(length_bytes), payload);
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

}  // namespace

size_t JournalPayloadBytes(size_t reports) {
  return kRecordFixedPayloadBytes + kRecordReportBytes * reports;
}

std::string EncodeJournalRecord(int64_t reports_rejected,
                                int64_t requests_rejected,
                                const std::vector<Report>& reports) {
  const size_t payload_bytes = JournalPayloadBytes(reports.size());
  LUXRL_CHECK(!reports.empty() && payload_bytes <= kMaxJournalPayloadBytes);
  std::string record;
  record.reserve(kJournalRecordHeaderBytes + payload_bytes);
  PutLe<uint32_t>(&record, kRecordMagic);
  PutLe<uint32_t>(&record, static_cast<uint32_t>(payload_bytes));
  PutLe<uint32_t>(&record, 0);  // the CRC, below
  PutLe<uint64_t>(&record, static_cast<uint64_t>(reports_rejected));
  PutLe<uint64_t>(&record, static_cast<uint64_t>(requests_rejected));
  PutLe<uint32_t>(&record, static_cast<uint32_t>(reports.size()));
  for (const Report& report : reports) {
    PutLe<uint64_t>(&record, static_cast<uint64_t>(report.a));
    PutLe<uint64_t>(&record, static_cast<uint64_t>(report.b));
    record.push_back(static_cast<char>(OutcomeByte(report.outcome)));
  }
  LUXRL_CHECK(record.size() == kJournalRecordHeaderBytes + payload_bytes);
  const std::string_view view = record;
  const uint32_t crc =
      RecordCrc(view.substr(4, 4), view.substr(kJournalRecordHeaderBytes));
  for (int i = 0; i < 4; ++i) {
    record[8 + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
  }
  return record;
}

namespace {

// The checks of IntactJournalRecordAt in order; nullopt when the record is
// intact (then sets `payload` and `end`), else what is wrong.
std::optional<std::string> CheckRecordAt(std::string_view text, size_t pos,
                                         std::string_view* payload,
                                         size_t* end) {
  if (pos > text.size() || text.size() - pos < kJournalRecordHeaderBytes) {
    return absl::StrCat(pos > text.size() ? 0 : text.size() - pos,
                        " bytes, shorter than a record header (cut short)");
  }
  if (GetLe<uint32_t>(text, pos) != kRecordMagic) {
    return std::string("no record magic (damaged or never written)");
  }
  const size_t length = GetLe<uint32_t>(text, pos + 4);
  if (length > kMaxJournalPayloadBytes) {
    return absl::StrCat("a record length of ", length,
                        " bytes, over the limit (damaged)");
  }
  const size_t present = text.size() - pos - kJournalRecordHeaderBytes;
  if (present < length) {
    return absl::StrCat("a record of ", length, " payload bytes with only ",
                        present, " present (cut short)");
  }
  const std::string_view body =
      text.substr(pos + kJournalRecordHeaderBytes, length);
  if (RecordCrc(text.substr(pos + 4, 4), body) !=
      GetLe<uint32_t>(text, pos + 8)) {
    return std::string(
        "a whole record whose CRC-32 does not match (damaged, or a write "
        "that never completed)");
  }
  *payload = body;
  *end = pos + kJournalRecordHeaderBytes + length;
  return std::nullopt;
}

}  // namespace

bool IntactJournalRecordAt(std::string_view text, size_t pos,
                           std::string_view* payload, size_t* end) {
  return !CheckRecordAt(text, pos, payload, end).has_value();
}

std::string DescribeJournalRecordAt(std::string_view text, size_t pos) {
  std::string_view unused_payload;
  size_t unused_end = 0;
  return CheckRecordAt(text, pos, &unused_payload, &unused_end)
      .value_or("an intact record");
}

std::optional<size_t> NextIntactJournalRecord(std::string_view text,
                                              size_t pos) {
  for (size_t later = text.find(kJournalRecordMagic, pos + 1);
       later != std::string_view::npos;
       later = text.find(kJournalRecordMagic, later + 1)) {
    std::string_view unused_payload;
    size_t unused_end = 0;
    if (IntactJournalRecordAt(text, later, &unused_payload, &unused_end)) {
      return later;
    }
  }
  return std::nullopt;
}

absl::StatusOr<JournalRecord> DecodeJournalPayload(std::string_view payload) {
  if (payload.size() < kRecordFixedPayloadBytes) {
    return absl::DataLossError(
        absl::StrCat("record payload of ", payload.size(),
                     " bytes is shorter than its fixed part"));
  }
  const uint64_t reports_rejected = GetLe<uint64_t>(payload, 0);
  const uint64_t requests_rejected = GetLe<uint64_t>(payload, 8);
  const size_t count = GetLe<uint32_t>(payload, 16);
  if (count == 0) return absl::DataLossError("record without reports");
  if (payload.size() != JournalPayloadBytes(count)) {
    return absl::DataLossError(
        absl::StrCat("record payload of ", payload.size(), " bytes for ", count,
                     " reports (expected ", JournalPayloadBytes(count), ")"));
  }
  constexpr uint64_t kMax = std::numeric_limits<int64_t>::max();
  if (reports_rejected > kMax || requests_rejected > kMax) {
    return absl::DataLossError("record counter out of range");
  }
  JournalRecord record;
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
    record.reports.push_back(Report{
        static_cast<int64_t>(GetLe<uint64_t>(payload, pos)),
        static_cast<int64_t>(GetLe<uint64_t>(payload, pos + 8)), *outcome});
  }
  return record;
}

std::string JournalFileName(int64_t generation) {
  return absl::StrCat(kJournalPrefix, generation);
}

namespace {

// A decimal number without leading zeros, at most 18 digits.
std::optional<int64_t> ParseDecimal(std::string_view digits) {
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

constexpr char kMovedAsideSuffix[] = ".unexpected";

}  // namespace

std::optional<int64_t> ParseJournalFileName(std::string_view name) {
  const std::string_view prefix = kJournalPrefix;
  if (name.substr(0, prefix.size()) != prefix) return std::nullopt;
  return ParseDecimal(name.substr(prefix.size()));
}

std::string MovedAsideJournalFileName(int64_t generation, int64_t k) {
  std::string name =
      absl::StrCat(JournalFileName(generation), kMovedAsideSuffix);
  if (k > 0) absl::StrAppend(&name, "-", k);
  return name;
}

std::optional<int64_t> ParseMovedAsideJournalFileName(std::string_view name) {
  const size_t suffix = name.find(kMovedAsideSuffix);
  if (suffix == std::string_view::npos) return std::nullopt;
  const std::string_view rest =
      name.substr(suffix + std::string_view(kMovedAsideSuffix).size());
  if (!rest.empty() &&
      (rest[0] != '-' || !ParseDecimal(rest.substr(1)).has_value())) {
    return std::nullopt;
  }
  return ParseJournalFileName(name.substr(0, suffix));
}

}  // namespace luxrl::league
