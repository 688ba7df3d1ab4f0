#include "league/payoff.h"

#include <cmath>
#include <limits>

#include "absl/status/status.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::league {
namespace {

using ::testing::HasSubstr;

constexpr double kTol = 1e-12;

void ExpectCounts(const PayoffCounts& c, double wins, double draws,
                  double losses) {
  EXPECT_NEAR(c.wins, wins, kTol);
  EXPECT_NEAR(c.draws, draws, kTol);
  EXPECT_NEAR(c.losses, losses, kTol);
}

TEST(OutcomeTest, NamesRoundTripAndErrors) {
  for (Outcome o : {Outcome::kWin, Outcome::kDraw, Outcome::kLoss}) {
    ASSERT_OK_AND_ASSIGN(Outcome parsed, ParseOutcome(OutcomeName(o)));
    EXPECT_EQ(parsed, o);
  }
  EXPECT_EQ(Reverse(Outcome::kWin), Outcome::kLoss);
  EXPECT_EQ(Reverse(Outcome::kLoss), Outcome::kWin);
  EXPECT_EQ(Reverse(Outcome::kDraw), Outcome::kDraw);
  EXPECT_THAT(ParseOutcome("Win"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("expected one of: win, draw, loss")));
  EXPECT_THAT(ParseOutcome(""), StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(PayoffTableTest, UnplayedPairsAreEven) {
  PayoffTable table;
  EXPECT_DOUBLE_EQ(table.decay(), 0.99);
  EXPECT_EQ(table.WinRate(1, 2), 0.5);
  EXPECT_EQ(table.WinRate(2, 1), 0.5);
  EXPECT_EQ(table.Games(1, 2), 0.0);
  EXPECT_EQ(table.WinRate(7, 7), 0.5);
  ExpectCounts(table.Counts(1, 2), 0, 0, 0);
  EXPECT_EQ(table.num_pairs(), 0u);
}

TEST(PayoffTableTest, DecayAndWinRatesByHand) {
  PayoffTable table;  // decay 0.99
  // 1 beats 2.
  ASSERT_OK(table.Update(1, 2, Outcome::kWin));
  ExpectCounts(table.Counts(1, 2), 1, 0, 0);
  ExpectCounts(table.Counts(2, 1), 0, 0, 1);
  EXPECT_NEAR(table.Games(1, 2), 1.0, kTol);
  EXPECT_NEAR(table.WinRate(1, 2), 1.0, kTol);
  EXPECT_NEAR(table.WinRate(2, 1), 0.0, kTol);

  // Draw: wins decay to 0.99, draws = 1.
  ASSERT_OK(table.Update(1, 2, Outcome::kDraw));
  ExpectCounts(table.Counts(1, 2), 0.99, 1, 0);
  EXPECT_NEAR(table.Games(2, 1), 1.99, kTol);
  EXPECT_NEAR(table.WinRate(1, 2), 1.49 / 1.99, kTol);
  EXPECT_NEAR(table.WinRate(2, 1), 0.5 / 1.99, kTol);

  // 2 reports a win against 1 (a loss for 1).
  ASSERT_OK(table.Update(2, 1, Outcome::kWin));
  ExpectCounts(table.Counts(1, 2), 0.9801, 0.99, 1);
  ExpectCounts(table.Counts(2, 1), 1, 0.99, 0.9801);
  EXPECT_NEAR(table.Games(1, 2), 2.9701, kTol);
  EXPECT_NEAR(table.WinRate(1, 2), 1.4751 / 2.9701, kTol);
  EXPECT_NEAR(table.WinRate(2, 1), 1.495 / 2.9701, kTol);
  EXPECT_NEAR(table.WinRate(1, 2) + table.WinRate(2, 1), 1.0, kTol);

  // 1 reports a loss against 2: the same as 2 reporting a win.
  ASSERT_OK(table.Update(1, 2, Outcome::kLoss));
  ExpectCounts(table.Counts(1, 2), 0.970299, 0.9801, 1.99);
  EXPECT_NEAR(table.Games(1, 2), 3.940399, kTol);
  EXPECT_NEAR(table.WinRate(1, 2), (0.970299 + 0.49005) / 3.940399, kTol);
  EXPECT_EQ(table.num_pairs(), 1u);
}

TEST(PayoffTableTest, OnlyTheUpdatedPairDecays) {
  PayoffTable table;
  ASSERT_OK(table.Update(1, 3, Outcome::kLoss));
  for (int i = 0; i < 5; ++i) ASSERT_OK(table.Update(1, 2, Outcome::kWin));
  ExpectCounts(table.Counts(1, 3), 0, 0, 1);
  ExpectCounts(table.Counts(3, 1), 1, 0, 0);
  // 1 + 0.99 + 0.99^2 + 0.99^3 + 0.99^4.
  EXPECT_NEAR(table.Games(1, 2), 4.90099501, kTol);
  EXPECT_NEAR(table.WinRate(1, 2), 1.0, kTol);
  EXPECT_NEAR(table.WinRate(1, 3), 0.0, kTol);
  EXPECT_NEAR(table.WinRate(2, 3), 0.5, kTol);
  EXPECT_EQ(table.num_pairs(), 2u);
}

TEST(PayoffTableTest, ConfigurableDecay) {
  ASSERT_OK_AND_ASSIGN(PayoffTable table, PayoffTable::Create(0.5));
  EXPECT_EQ(table.decay(), 0.5);
  ASSERT_OK(table.Update(10, 20, Outcome::kWin));
  ASSERT_OK(table.Update(10, 20, Outcome::kWin));
  ASSERT_OK(table.Update(20, 10, Outcome::kWin));
  ExpectCounts(table.Counts(10, 20), 0.75, 0, 1);
  EXPECT_NEAR(table.WinRate(10, 20), 3.0 / 7.0, kTol);
  EXPECT_NEAR(table.WinRate(20, 10), 4.0 / 7.0, kTol);

  ASSERT_OK_AND_ASSIGN(PayoffTable plain, PayoffTable::Create(1.0));
  for (int i = 0; i < 3; ++i) ASSERT_OK(plain.Update(-5, 8, Outcome::kWin));
  ASSERT_OK(plain.Update(8, -5, Outcome::kDraw));
  ExpectCounts(plain.Counts(-5, 8), 3, 1, 0);
  EXPECT_EQ(plain.WinRate(-5, 8), 3.5 / 4.0);
  EXPECT_EQ(plain.WinRate(8, -5), 0.5 / 4.0);
}

TEST(PayoffTableTest, BadDecayIsRejected) {
  for (double d : {0.0, -0.5, 1.0000001, std::nan(""),
                   std::numeric_limits<double>::infinity()}) {
    EXPECT_THAT(PayoffTable::Create(d),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("decay must be in (0, 1]")))
        << d;
  }
}

TEST(PayoffTableTest, SelfUpdateIsRejectedAndChangesNothing) {
  PayoffTable table;
  EXPECT_THAT(table.Update(4, 4, Outcome::kWin),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("against itself")));
  EXPECT_EQ(table.num_pairs(), 0u);
  EXPECT_EQ(table.WinRate(4, 4), 0.5);
}

TEST(PayoffTableTest, RemoveDropsBothOrientations) {
  PayoffTable table;
  ASSERT_OK(table.Update(1, 2, Outcome::kWin));
  ASSERT_OK(table.Update(3, 1, Outcome::kWin));
  ASSERT_OK(table.Update(2, 3, Outcome::kDraw));
  EXPECT_EQ(table.num_pairs(), 3u);

  EXPECT_EQ(table.Remove(1), 2u);
  EXPECT_EQ(table.num_pairs(), 1u);
  EXPECT_EQ(table.WinRate(1, 2), 0.5);
  EXPECT_EQ(table.WinRate(3, 1), 0.5);
  EXPECT_EQ(table.Games(1, 3), 0.0);
  ExpectCounts(table.Counts(2, 3), 0, 1, 0);
  EXPECT_EQ(table.Remove(1), 0u);
  EXPECT_EQ(table.Remove(99), 0u);

  // A removed id starts fresh, without the old counts' decay.
  ASSERT_OK(table.Update(2, 1, Outcome::kLoss));
  ExpectCounts(table.Counts(1, 2), 1, 0, 0);
}

TEST(PayoffTableTest, SnapshotRoundTrip) {
  ASSERT_OK_AND_ASSIGN(PayoffTable table, PayoffTable::Create(0.9));
  ASSERT_OK(table.Update(5, 3, Outcome::kWin));
  ASSERT_OK(table.Update(5, 3, Outcome::kDraw));
  ASSERT_OK(table.Update(1, 9, Outcome::kLoss));
  ASSERT_OK(table.Update(3, 1, Outcome::kWin));

  const PayoffSnapshot snap = table.Snapshot();
  EXPECT_EQ(snap.decay, 0.9);
  ASSERT_EQ(snap.rows.size(), 3u);
  // Canonical orientation a < b, sorted.
  EXPECT_EQ(snap.rows[0].a, 1);
  EXPECT_EQ(snap.rows[0].b, 3);
  EXPECT_EQ(snap.rows[1].a, 1);
  EXPECT_EQ(snap.rows[1].b, 9);
  EXPECT_EQ(snap.rows[2].a, 3);
  EXPECT_EQ(snap.rows[2].b, 5);
  EXPECT_NEAR(snap.rows[2].wins, 0, kTol);
  EXPECT_NEAR(snap.rows[2].draws, 1, kTol);
  EXPECT_NEAR(snap.rows[2].losses, 0.9, kTol);

  ASSERT_OK_AND_ASSIGN(PayoffTable restored, PayoffTable::FromSnapshot(snap));
  EXPECT_EQ(restored.decay(), 0.9);
  EXPECT_EQ(restored.num_pairs(), 3u);
  for (int64_t a : {1, 3, 5, 9}) {
    for (int64_t b : {1, 3, 5, 9}) {
      EXPECT_EQ(restored.WinRate(a, b), table.WinRate(a, b));
      EXPECT_EQ(restored.Games(a, b), table.Games(a, b));
    }
  }
  // Updates continue with the restored decay.
  ASSERT_OK(restored.Update(3, 5, Outcome::kWin));
  ExpectCounts(restored.Counts(3, 5), 1, 0.9, 0.81);
}

TEST(PayoffTableTest, FromSnapshotAcceptsEitherOrientation) {
  PayoffSnapshot snap;
  snap.rows.push_back({5, 3, 2, 1, 0});  // 5 vs 3
  ASSERT_OK_AND_ASSIGN(PayoffTable table, PayoffTable::FromSnapshot(snap));
  ExpectCounts(table.Counts(5, 3), 2, 1, 0);
  ExpectCounts(table.Counts(3, 5), 0, 1, 2);
  EXPECT_NEAR(table.WinRate(5, 3), 2.5 / 3.0, kTol);
  EXPECT_EQ(table.Snapshot().rows[0].a, 3);
}

TEST(PayoffTableTest, FromSnapshotValidates) {
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    PayoffSnapshot snap;
    const char* message;
  };
  const Case cases[] = {
      {{0.99, {{1, 2, -1, 0, 0}}}, "row 0: wins must be finite and >= 0"},
      {{0.99, {{1, 2, 0, nan, 0}}}, "row 0: draws must be finite and >= 0"},
      {{0.99, {{1, 2, 1, 0, 0}, {1, 3, 0, 0, inf}}},
       "row 1: losses must be finite and >= 0"},
      {{0.99, {{4, 4, 1, 0, 0}}}, "row 0: self pair (4, 4)"},
      {{0.99, {{1, 2, 1, 0, 0}, {1, 2, 1, 0, 0}}},
       "row 1: pair (1, 2) appears more than once"},
      {{0.99, {{1, 2, 1, 0, 0}, {2, 1, 0, 0, 1}}},
       "row 1: pair (2, 1) appears more than once"},
      {{0.0, {}}, "decay must be in (0, 1]"},
      {{nan, {}}, "decay must be in (0, 1]"},
  };
  for (const Case& c : cases) {
    EXPECT_THAT(
        PayoffTable::FromSnapshot(c.snap),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(c.message)));
  }
  // An empty snapshot is a valid empty table.
  ASSERT_OK_AND_ASSIGN(PayoffTable empty,
                       PayoffTable::FromSnapshot(PayoffSnapshot{}));
  EXPECT_EQ(empty.num_pairs(), 0u);
}

}  // namespace
}  // namespace luxrl::league
