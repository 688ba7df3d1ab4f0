// Tests of common/util/status_macros.h and common/util/status_matchers.h.

#include "absl/status/status.h"

#include <memory>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "common/util/status_macros.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest-spi.h"
#include "gtest/gtest.h"

namespace luxrl {
namespace {

using ::testing::_;
using ::testing::DescribeMatcher;
using ::testing::ExplainMatchResult;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StringMatchResultListener;

absl::StatusOr<int> ParsePositive(int x) {
  if (x <= 0) return absl::InvalidArgumentError("not positive");
  return x;
}

absl::StatusOr<std::unique_ptr<int>> MakeBox(int x) {
  if (x < 0) return absl::OutOfRangeError("negative box");
  return std::make_unique<int>(x);
}

// ---------------------------------------------------------------------------
// RETURN_IF_ERROR
// ---------------------------------------------------------------------------

absl::Status ReturnIfErrorStatus(absl::Status input, int* reached) {
  RETURN_IF_ERROR(input);
  ++*reached;
  return absl::OkStatus();
}

absl::Status ReturnIfErrorStatusOr(int x, int* reached) {
  RETURN_IF_ERROR(ParsePositive(x));
  ++*reached;
  return absl::OkStatus();
}

TEST(ReturnIfErrorTest, OkStatusContinues) {
  int reached = 0;
  EXPECT_TRUE(ReturnIfErrorStatus(absl::OkStatus(), &reached).ok());
  EXPECT_EQ(reached, 1);
}

TEST(ReturnIfErrorTest, ErrorStatusReturnsIt) {
  int reached = 0;
  const absl::Status status =
      ReturnIfErrorStatus(absl::NotFoundError("missing"), &reached);
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(status.message(), "missing");
  EXPECT_EQ(reached, 0);
}

TEST(ReturnIfErrorTest, AcceptsStatusOr) {
  int reached = 0;
  EXPECT_TRUE(ReturnIfErrorStatusOr(3, &reached).ok());
  EXPECT_EQ(reached, 1);
  const absl::Status status = ReturnIfErrorStatusOr(-3, &reached);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(reached, 1);
}

absl::Status CountedStatus(int* calls, absl::Status result) {
  ++*calls;
  return result;
}

absl::Status EvaluatesOnce(int* calls) {
  RETURN_IF_ERROR(CountedStatus(calls, absl::OkStatus()));
  RETURN_IF_ERROR(CountedStatus(calls, absl::InternalError("boom")));
  RETURN_IF_ERROR(CountedStatus(calls, absl::OkStatus()));
  return absl::OkStatus();
}

TEST(ReturnIfErrorTest, EvaluatesExpressionExactlyOnce) {
  int calls = 0;
  EXPECT_EQ(EvaluatesOnce(&calls).code(), absl::StatusCode::kInternal);
  EXPECT_EQ(calls, 2);
}

absl::Status InUnbracedIfElse(bool check, absl::Status input, int* branch) {
  if (check)
    RETURN_IF_ERROR(input);
  else
    *branch = 2;
  if (*branch == 0) *branch = 1;
  return absl::OkStatus();
}

TEST(ReturnIfErrorTest, IsASingleStatement) {
  int branch = 0;
  EXPECT_EQ(InUnbracedIfElse(true, absl::AbortedError("x"), &branch).code(),
            absl::StatusCode::kAborted);
  EXPECT_EQ(branch, 0);
  EXPECT_TRUE(InUnbracedIfElse(true, absl::OkStatus(), &branch).ok());
  EXPECT_EQ(branch, 1);
  branch = 0;
  EXPECT_TRUE(InUnbracedIfElse(false, absl::AbortedError("x"), &branch).ok());
  EXPECT_EQ(branch, 2);
}

absl::StatusOr<std::string> ReturnIfErrorInStatusOrFunction(absl::Status in) {
  RETURN_IF_ERROR(in);
  return std::string("done");
}

TEST(ReturnIfErrorTest, WorksInFunctionReturningStatusOr) {
  EXPECT_EQ(*ReturnIfErrorInStatusOrFunction(absl::OkStatus()), "done");
  EXPECT_EQ(
      ReturnIfErrorInStatusOrFunction(absl::UnavailableError("down")).status(),
      absl::UnavailableError("down"));
}

// ---------------------------------------------------------------------------
// ASSIGN_OR_RETURN
// ---------------------------------------------------------------------------

absl::StatusOr<int> SumOfTwo(int a, int b) {
  ASSIGN_OR_RETURN(auto x, ParsePositive(a));
  ASSIGN_OR_RETURN(const int y, ParsePositive(b));
  return x + y;
}

TEST(AssignOrReturnTest, DeclaresWithAutoAndType) {
  absl::StatusOr<int> sum = SumOfTwo(2, 5);
  ASSERT_TRUE(sum.ok());
  EXPECT_EQ(*sum, 7);
}

TEST(AssignOrReturnTest, PropagatesFirstError) {
  EXPECT_EQ(SumOfTwo(-1, 5).status(),
            absl::InvalidArgumentError("not positive"));
  EXPECT_EQ(SumOfTwo(1, 0).status(),
            absl::InvalidArgumentError("not positive"));
}

absl::Status AssignToExisting(int a, int* out) {
  int value = -100;
  ASSIGN_OR_RETURN(value, ParsePositive(a));
  *out = value;
  return absl::OkStatus();
}

TEST(AssignOrReturnTest, AssignsToExistingLvalue) {
  int out = 0;
  EXPECT_TRUE(AssignToExisting(4, &out).ok());
  EXPECT_EQ(out, 4);
  out = 0;
  EXPECT_EQ(AssignToExisting(-4, &out).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(out, 0);
}

absl::StatusOr<std::string> DeclareString(int a) {
  ASSIGN_OR_RETURN(std::string s, absl::StatusOr<std::string>(
                                      a > 0 ? absl::StatusOr<std::string>("ok")
                                            : absl::NotFoundError("nope")));
  return s + "!";
}

TEST(AssignOrReturnTest, DeclaresExplicitType) {
  EXPECT_EQ(*DeclareString(1), "ok!");
  EXPECT_EQ(DeclareString(0).status().code(), absl::StatusCode::kNotFound);
}

absl::StatusOr<int> UnboxMoveOnly(int a) {
  ASSIGN_OR_RETURN(std::unique_ptr<int> box, MakeBox(a));
  return *box;
}

TEST(AssignOrReturnTest, MovesMoveOnlyValues) {
  EXPECT_EQ(*UnboxMoveOnly(9), 9);
  EXPECT_EQ(UnboxMoveOnly(-9).status().code(), absl::StatusCode::kOutOfRange);
}

absl::StatusOr<int> CountedValue(int* calls, int value) {
  ++*calls;
  return ParsePositive(value);
}

absl::Status AssignEvaluatesOnce(int* calls, int* out) {
  ASSIGN_OR_RETURN(*out, CountedValue(calls, 6));
  return absl::OkStatus();
}

TEST(AssignOrReturnTest, EvaluatesExpressionExactlyOnce) {
  int calls = 0;
  int out = 0;
  EXPECT_TRUE(AssignEvaluatesOnce(&calls, &out).ok());
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(out, 6);
}

// ---------------------------------------------------------------------------
// Matchers
// ---------------------------------------------------------------------------

TEST(IsOkTest, MatchesOkStatusAndStatusOr) {
  EXPECT_THAT(absl::OkStatus(), IsOk());
  EXPECT_THAT(absl::StatusOr<int>(3), IsOk());
  EXPECT_THAT(absl::CancelledError("c"), Not(IsOk()));
  EXPECT_THAT(absl::StatusOr<int>(absl::CancelledError("c")), Not(IsOk()));
}

TEST(IsOkTest, DescribesAndExplains) {
  EXPECT_EQ(DescribeMatcher<absl::Status>(IsOk()), "is OK");
  EXPECT_EQ(DescribeMatcher<absl::Status>(IsOk(), /*negation=*/true),
            "is not OK");
  StringMatchResultListener listener;
  EXPECT_FALSE(
      ExplainMatchResult(IsOk(), absl::NotFoundError("no file"), &listener));
  EXPECT_EQ(listener.str(), "which has status NOT_FOUND: no file");
}

TEST(StatusIsTest, MatchesCode) {
  EXPECT_THAT(absl::NotFoundError("x"), StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(absl::StatusOr<std::string>(absl::NotFoundError("x")),
              StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(absl::OkStatus(), StatusIs(absl::StatusCode::kOk));
  EXPECT_THAT(absl::StatusOr<int>(1), StatusIs(absl::StatusCode::kOk));
}

TEST(StatusIsTest, RejectsWrongCode) {
  EXPECT_THAT(absl::NotFoundError("x"),
              Not(StatusIs(absl::StatusCode::kInvalidArgument)));
  EXPECT_THAT(absl::StatusOr<int>(5),
              Not(StatusIs(absl::StatusCode::kInternal)));

  StringMatchResultListener listener;
  EXPECT_FALSE(ExplainMatchResult(StatusIs(absl::StatusCode::kInvalidArgument),
                                  absl::NotFoundError("x"), &listener));
  EXPECT_THAT(listener.str(), HasSubstr("which has status NOT_FOUND: x"));
  EXPECT_THAT(listener.str(), HasSubstr("whose code does not match"));
}

TEST(StatusIsTest, MatchesCodeAndMessage) {
  const absl::Status status = absl::InvalidArgumentError("bad unit id 7");
  EXPECT_THAT(status,
              StatusIs(absl::StatusCode::kInvalidArgument, "bad unit id 7"));
  EXPECT_THAT(status, StatusIs(absl::StatusCode::kInvalidArgument,
                               std::string("bad unit id 7")));
  EXPECT_THAT(status, StatusIs(absl::StatusCode::kInvalidArgument,
                               HasSubstr("unit id")));
  EXPECT_THAT(status, StatusIs(_, HasSubstr("7")));
  EXPECT_THAT(absl::StatusOr<double>(status),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("bad")));
}

TEST(StatusIsTest, RejectsWrongMessage) {
  const absl::Status status = absl::InvalidArgumentError("bad unit id 7");
  EXPECT_THAT(status,
              Not(StatusIs(absl::StatusCode::kInvalidArgument, "bad unit")));
  EXPECT_THAT(status, Not(StatusIs(absl::StatusCode::kInvalidArgument,
                                   HasSubstr("factory"))));
  EXPECT_THAT(status,
              Not(StatusIs(absl::StatusCode::kNotFound, HasSubstr("unit"))));

  StringMatchResultListener listener;
  EXPECT_FALSE(ExplainMatchResult(
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("factory")),
      status, &listener));
  EXPECT_THAT(listener.str(), HasSubstr("whose message does not match"));
}

TEST(StatusIsTest, Describes) {
  EXPECT_EQ(DescribeMatcher<absl::Status>(
                StatusIs(absl::StatusCode::kNotFound, HasSubstr("map"))),
            "has a status code that is equal to NOT_FOUND, and a message that "
            "has substring \"map\"");
  EXPECT_EQ(DescribeMatcher<absl::StatusOr<int>>(
                StatusIs(absl::StatusCode::kNotFound), /*negation=*/true),
            "has a status code that isn't equal to NOT_FOUND, or a message "
            "that never matches");
}

// ---------------------------------------------------------------------------
// Assertion macros
// ---------------------------------------------------------------------------

TEST(AssertionMacrosTest, PassOnOk) {
  EXPECT_OK(absl::OkStatus());
  EXPECT_OK(ParsePositive(1));
  ASSERT_OK(absl::OkStatus());
  ASSERT_OK(ParsePositive(2));
}

TEST(AssertionMacrosTest, AssertOkAndAssignDeclaresAndAssigns) {
  ASSERT_OK_AND_ASSIGN(auto a, ParsePositive(3));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<int> box, MakeBox(4));
  int existing = 0;
  ASSERT_OK_AND_ASSIGN(existing, ParsePositive(5));
  EXPECT_EQ(a, 3);
  EXPECT_EQ(*box, 4);
  EXPECT_EQ(existing, 5);
}

TEST(AssertionMacrosTest, ExpectOkFailsOnError) {
  EXPECT_NONFATAL_FAILURE(EXPECT_OK(absl::NotFoundError("gone")),
                          "which has status NOT_FOUND: gone");
  EXPECT_NONFATAL_FAILURE(EXPECT_OK(ParsePositive(0)), "not positive");
}

TEST(AssertionMacrosTest, AssertOkFailsOnError) {
  EXPECT_FATAL_FAILURE(ASSERT_OK(absl::InternalError("kaput")),
                       "which has status INTERNAL: kaput");
}

void AssignFromError(bool* after) {
  *after = false;
  ASSERT_OK_AND_ASSIGN(int value, ParsePositive(-1));
  (void)value;
  *after = true;
}

TEST(AssertionMacrosTest, AssertOkAndAssignFailsAndStops) {
  static bool after = true;
  EXPECT_FATAL_FAILURE(AssignFromError(&after),
                       "ParsePositive(-1) is OK\n  Actual: INVALID_ARGUMENT");
  EXPECT_FALSE(after);
}

}  // namespace
}  // namespace luxrl
