// gMock matchers and assertion macros for absl::Status and absl::StatusOr<T>.
// For tests only.
//
// Matchers (in namespace luxrl); each accepts both absl::Status and
// absl::StatusOr<T>:
//
//   IsOk()                           the status is OK.
//   StatusIs(code)                   the status code matches `code`.
//   StatusIs(code, message_matcher)  the code matches `code` and the message
//                                    matches `message_matcher`.
//
// `code` is an absl::StatusCode or a matcher of absl::StatusCode (e.g.
// testing::_); `message_matcher` is a std::string, a string literal, or a
// matcher of std::string (e.g. testing::HasSubstr("bad")).
//
// Macros:
//
//   EXPECT_OK(expr);                 non-fatal: expr is OK.
//   ASSERT_OK(expr);                 fatal: expr is OK.
//   ASSERT_OK_AND_ASSIGN(lhs, rexpr);
//     Fatal unless the absl::StatusOr<T> `rexpr` is OK; then moves its value
//     into `lhs` (an lvalue or a declaration such as `auto x`). Expands to
//     several statements; the same restrictions as ASSIGN_OR_RETURN apply.
//
// Example:
//   EXPECT_THAT(Parse("x"), luxrl::StatusIs(absl::StatusCode::kInvalidArgument,
//                                           testing::HasSubstr("x")));
//   ASSERT_OK_AND_ASSIGN(auto value, Parse("1"));

#ifndef LUXRL_COMMON_UTIL_STATUS_MATCHERS_H_
#define LUXRL_COMMON_UTIL_STATUS_MATCHERS_H_

#include <ostream>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/status_macros.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl {
namespace status_matchers_internal {

inline const absl::Status& GetStatus(const absl::Status& status) {
  return status;
}
template <typename T>
const absl::Status& GetStatus(const absl::StatusOr<T>& status_or) {
  return status_or.status();
}

// Implementation of IsOk(), used through testing::PolymorphicMatcher.
class IsOkMatcherImpl {
 public:
  template <typename StatusType>
  bool MatchAndExplain(const StatusType& actual,
                       ::testing::MatchResultListener* listener) const {
    const absl::Status& status = GetStatus(actual);
    if (!status.ok()) {
      *listener << "which has status " << status;
    }
    return status.ok();
  }

  void DescribeTo(std::ostream* os) const { *os << "is OK"; }
  void DescribeNegationTo(std::ostream* os) const { *os << "is not OK"; }
};

// Implementation of StatusIs(), used through testing::PolymorphicMatcher.
class StatusIsMatcherImpl {
 public:
  StatusIsMatcherImpl(::testing::Matcher<absl::StatusCode> code_matcher,
                      ::testing::Matcher<const std::string&> message_matcher)
      : code_matcher_(std::move(code_matcher)),
        message_matcher_(std::move(message_matcher)) {}

  template <typename StatusType>
  bool MatchAndExplain(const StatusType& actual,
                       ::testing::MatchResultListener* listener) const {
    const absl::Status& status = GetStatus(actual);
    *listener << "which has status " << status;

    ::testing::StringMatchResultListener code_listener;
    if (!code_matcher_.MatchAndExplain(status.code(), &code_listener)) {
      *listener << ", whose code does not match";
      AppendExplanation(code_listener.str(), listener);
      return false;
    }
    const std::string message(status.message());
    ::testing::StringMatchResultListener message_listener;
    if (!message_matcher_.MatchAndExplain(message, &message_listener)) {
      *listener << ", whose message does not match";
      AppendExplanation(message_listener.str(), listener);
      return false;
    }
    return true;
  }

  void DescribeTo(std::ostream* os) const {
    *os << "has a status code that ";
    code_matcher_.DescribeTo(os);
    *os << ", and a message that ";
    message_matcher_.DescribeTo(os);
  }

  void DescribeNegationTo(std::ostream* os) const {
    *os << "has a status code that ";
    code_matcher_.DescribeNegationTo(os);
    *os << ", or a message that ";
    message_matcher_.DescribeNegationTo(os);
  }

 private:
  static void AppendExplanation(const std::string& explanation,
                                ::testing::MatchResultListener* listener) {
    if (!explanation.empty()) *listener << " (" << explanation << ")";
  }

  ::testing::Matcher<absl::StatusCode> code_matcher_;
  ::testing::Matcher<const std::string&> message_matcher_;
};

}  // namespace status_matchers_internal

// Matches an OK absl::Status or absl::StatusOr<T>.
inline ::testing::PolymorphicMatcher<status_matchers_internal::IsOkMatcherImpl>
IsOk() {
  return ::testing::MakePolymorphicMatcher(
      status_matchers_internal::IsOkMatcherImpl());
}

// Matches an absl::Status or absl::StatusOr<T> whose code matches `code` and
// whose message matches `message`.
template <typename CodeMatcher, typename MessageMatcher>
::testing::PolymorphicMatcher<status_matchers_internal::StatusIsMatcherImpl>
StatusIs(CodeMatcher&& code, MessageMatcher&& message) {
  return ::testing::MakePolymorphicMatcher(
      status_matchers_internal::StatusIsMatcherImpl(
          ::testing::MatcherCast<absl::StatusCode>(
              std::forward<CodeMatcher>(code)),
          ::testing::MatcherCast<const std::string&>(
              std::forward<MessageMatcher>(message))));
}

// Matches an absl::Status or absl::StatusOr<T> whose code matches `code`,
// whatever its message.
template <typename CodeMatcher>
::testing::PolymorphicMatcher<status_matchers_internal::StatusIsMatcherImpl>
StatusIs(CodeMatcher&& code) {
  return StatusIs(std::forward<CodeMatcher>(code), ::testing::_);
}

// Matches an OK absl::StatusOr<T> whose value matches `value_matcher`.
MATCHER_P(IsOkAndHolds, value_matcher,
          negation ? "is not OK or holds another value"
                   : "is OK and holds a matching value") {
  if (!arg.ok()) {
    *result_listener << "which has status " << arg.status();
    return false;
  }
  return ::testing::ExplainMatchResult(value_matcher, *arg, result_listener);
}

}  // namespace luxrl

#define EXPECT_OK(expr) EXPECT_THAT(expr, ::luxrl::IsOk())
#define ASSERT_OK(expr) ASSERT_THAT(expr, ::luxrl::IsOk())

#define ASSERT_OK_AND_ASSIGN(lhs, rexpr)                                   \
  LUXRL_ASSERT_OK_AND_ASSIGN_IMPL(                                         \
      LUXRL_STATUS_MACROS_CONCAT(luxrl_status_matchers_internal_statusor_, \
                                 __LINE__),                                \
      lhs, rexpr)

#define LUXRL_ASSERT_OK_AND_ASSIGN_IMPL(statusor, lhs, rexpr)                \
  auto statusor = (rexpr);                                                   \
  if (!statusor.ok()) {                                                      \
    FAIL() << "Expected: " #rexpr " is OK\n  Actual: " << statusor.status(); \
  }                                                                          \
  lhs = *std::move(statusor)

#endif  // LUXRL_COMMON_UTIL_STATUS_MATCHERS_H_
