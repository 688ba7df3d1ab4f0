#include "league/journal_format.h"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/crc32.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/payoff.h"
#include "league/records.h"

namespace luxrl::league {
namespace {

using ::testing::HasSubstr;

std::vector<Report> SomeReports() {
  return {
      {0, 1, Outcome::kWin}, {2, 0, Outcome::kDraw}, {1, 2, Outcome::kLoss}};
}

TEST(JournalFormatTest, EncodesTheDocumentedLayout) {
  const std::string record = EncodeJournalRecord(7, 9, SomeReports());
  ASSERT_EQ(record.size(), kJournalRecordHeaderBytes + JournalPayloadBytes(3));
  EXPECT_EQ(JournalPayloadBytes(3), 20u + 17u * 3u);
  EXPECT_EQ(record.substr(0, 4), kJournalRecordMagic);
  EXPECT_EQ(static_cast<unsigned char>(record[4]), JournalPayloadBytes(3));
  // The CRC (little-endian) covers the length bytes and the payload.
  const std::string_view view = record;
  const uint32_t crc = util::Crc32Extend(
      util::Crc32(view.substr(4, 4)), view.substr(kJournalRecordHeaderBytes));
  uint32_t stored = 0;
  for (int i = 0; i < 4; ++i) {
    stored |= static_cast<uint32_t>(static_cast<unsigned char>(record[8 + i]))
              << (8 * i);
  }
  EXPECT_EQ(stored, crc);
  EXPECT_EQ(static_cast<unsigned char>(record[12]), 7);  // reports_rejected
  EXPECT_EQ(static_cast<unsigned char>(record[20]), 9);  // requests_rejected
}

TEST(JournalFormatTest, RoundTrips) {
  const std::string text = EncodeJournalRecord(7, 9, SomeReports()) +
                           EncodeJournalRecord(8, 9, {{5, 6, Outcome::kWin}});
  std::string_view payload;
  size_t end = 0;
  ASSERT_TRUE(IntactJournalRecordAt(text, 0, &payload, &end));
  ASSERT_OK_AND_ASSIGN(JournalRecord first, DecodeJournalPayload(payload));
  EXPECT_EQ(first.reports_rejected, 7);
  EXPECT_EQ(first.requests_rejected, 9);
  ASSERT_EQ(first.reports.size(), 3u);
  EXPECT_EQ(first.reports[1].a, 2);
  EXPECT_EQ(first.reports[1].b, 0);
  EXPECT_EQ(first.reports[1].outcome, Outcome::kDraw);
  EXPECT_EQ(first.reports[2].outcome, Outcome::kLoss);
  ASSERT_TRUE(IntactJournalRecordAt(text, end, &payload, &end));
  EXPECT_EQ(end, text.size());
  ASSERT_OK_AND_ASSIGN(JournalRecord second, DecodeJournalPayload(payload));
  EXPECT_EQ(second.reports_rejected, 8);
  ASSERT_EQ(second.reports.size(), 1u);
  EXPECT_EQ(second.reports[0].a, 5);
}

TEST(JournalFormatTest, DamageIsDetected) {
  const std::string one = EncodeJournalRecord(0, 0, SomeReports());
  std::string text = one + one;
  std::string_view payload;
  size_t end = 0;
  // A cut-short record, a flipped payload byte, a bad magic.
  EXPECT_FALSE(IntactJournalRecordAt(std::string_view(one).substr(0, 30), 0,
                                     &payload, &end));
  text[20] ^= 1;
  EXPECT_FALSE(IntactJournalRecordAt(text, 0, &payload, &end));
  EXPECT_EQ(NextIntactJournalRecord(text, 0),
            std::optional<size_t>(one.size()));
  EXPECT_EQ(NextIntactJournalRecord(text, one.size()), std::nullopt);
  text[0] = 'X';
  EXPECT_FALSE(IntactJournalRecordAt(text, 0, &payload, &end));
  EXPECT_FALSE(IntactJournalRecordAt(text, text.size() + 1, &payload, &end));
}

TEST(JournalFormatTest, DescribesWhatIsWrongWithARecord) {
  const std::string one = EncodeJournalRecord(0, 0, SomeReports());
  EXPECT_EQ(DescribeJournalRecordAt(one, 0), "an intact record");
  EXPECT_THAT(DescribeJournalRecordAt(one.substr(0, 5), 0),
              HasSubstr("5 bytes, shorter than a record header"));
  EXPECT_THAT(DescribeJournalRecordAt(one.substr(0, 30), 0),
              HasSubstr(absl::StrCat("a record of ",
                                     one.size() - kJournalRecordHeaderBytes,
                                     " payload bytes with only 18 present")));
  std::string flipped = one;
  flipped[20] ^= 1;
  EXPECT_THAT(DescribeJournalRecordAt(flipped, 0),
              HasSubstr("a whole record whose CRC-32 does not match"));
  flipped[0] = 'X';
  EXPECT_THAT(DescribeJournalRecordAt(flipped, 0), HasSubstr("magic"));
  std::string long_length = one;
  long_length[7] = '\x7f';
  EXPECT_THAT(DescribeJournalRecordAt(long_length, 0),
              HasSubstr("over the limit"));
  EXPECT_THAT(DescribeJournalRecordAt(one, one.size() + 1),
              HasSubstr("0 bytes"));
}

TEST(JournalFormatTest, RejectsLayoutsTheWriterNeverProduces) {
  EXPECT_THAT(DecodeJournalPayload(std::string(19, '\0')),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("fixed part")));
  EXPECT_THAT(DecodeJournalPayload(std::string(20, '\0')),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("without")));
  std::string payload = EncodeJournalRecord(0, 0, {{0, 1, Outcome::kWin}})
                            .substr(kJournalRecordHeaderBytes);
  payload.back() = 3;  // outcome byte
  EXPECT_THAT(DecodeJournalPayload(payload),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("outcome byte")));
  payload.push_back(0);
  EXPECT_THAT(DecodeJournalPayload(payload),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("expected 37")));
}

TEST(JournalFormatTest, FileNames) {
  EXPECT_EQ(JournalFileName(0), "journal.0");
  EXPECT_EQ(JournalFileName(42), "journal.42");
  EXPECT_EQ(ParseJournalFileName("journal.42"), std::optional<int64_t>(42));
  EXPECT_EQ(ParseJournalFileName("journal.0"), std::optional<int64_t>(0));
  for (const char* bad : {"journal.", "journal.01", "journal.1x", "index.json",
                          "journal.1234567890123456789", "journal.-1"}) {
    EXPECT_EQ(ParseJournalFileName(bad), std::nullopt) << bad;
  }
  // Journals set aside by Open().
  EXPECT_EQ(MovedAsideJournalFileName(7, 0), "journal.7.unexpected");
  EXPECT_EQ(MovedAsideJournalFileName(7, 2), "journal.7.unexpected-2");
  EXPECT_EQ(ParseMovedAsideJournalFileName("journal.7.unexpected"),
            std::optional<int64_t>(7));
  EXPECT_EQ(ParseMovedAsideJournalFileName("journal.12.unexpected-3"),
            std::optional<int64_t>(12));
  for (const char* bad : {"journal.7.unexpected-", "journal.7.unexpected-01",
                          "journal.7.unexpectedx", "journal.x.unexpected",
                          "journal..unexpected", "journal.7.unexpected-1-2"}) {
    EXPECT_EQ(ParseMovedAsideJournalFileName(bad), std::nullopt) << bad;
    EXPECT_EQ(ParseJournalFileName(bad), std::nullopt) << bad;
  }
}

}  // namespace
}  // namespace luxrl::league
