// Early-return macros for absl::Status and absl::StatusOr<T>.
//
// Contract:
//
//   RETURN_IF_ERROR(expr);
//     `expr` is an absl::Status or an absl::StatusOr<T>. It is evaluated
//     exactly once. If it is not OK, the enclosing function returns its
//     absl::Status (the enclosing function must return absl::Status or
//     absl::StatusOr<U>). Otherwise execution continues. Expands to a single
//     statement, so it is safe in an unbraced if/else.
//
//   ASSIGN_OR_RETURN(lhs, rexpr);
//     `rexpr` is an absl::StatusOr<T> expression, evaluated exactly once. If it
//     is not OK, the enclosing function returns its status. Otherwise its value
//     is moved into `lhs`, which is either an existing lvalue (`x`, `*ptr`,
//     `obj.field`) or a declaration (`auto x`, `std::string s`,
//     `const auto& y`). Because it may declare a variable, it expands to
//     several statements: do not use it as the body of an unbraced
//     if/else/for/while. `lhs` must not contain unparenthesised commas (use a
//     type alias for `std::pair<A, B>`); `rexpr` may contain commas only
//     inside parentheses. Several uses may appear in one scope, but not two on
//     the same source line.

#ifndef LUXRL_COMMON_UTIL_STATUS_MACROS_H_
#define LUXRL_COMMON_UTIL_STATUS_MACROS_H_

#include <utility>

#include "absl/base/optimization.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace luxrl {
namespace status_macros_internal {

inline const absl::Status& GetStatus(const absl::Status& status) {
  return status;
}
inline absl::Status GetStatus(absl::Status&& status) {
  return std::move(status);
}
template <typename T>
const absl::Status& GetStatus(const absl::StatusOr<T>& status_or) {
  return status_or.status();
}
template <typename T>
absl::Status GetStatus(absl::StatusOr<T>&& status_or) {
  return std::move(status_or).status();
}

}  // namespace status_macros_internal
}  // namespace luxrl

#define LUXRL_STATUS_MACROS_CONCAT_INNER(x, y) x##y
#define LUXRL_STATUS_MACROS_CONCAT(x, y) LUXRL_STATUS_MACROS_CONCAT_INNER(x, y)

#define RETURN_IF_ERROR(expr)                                            \
  do {                                                                   \
    ::absl::Status luxrl_status_macros_internal_status =                 \
        ::luxrl::status_macros_internal::GetStatus(expr);                \
    if (ABSL_PREDICT_FALSE(!luxrl_status_macros_internal_status.ok())) { \
      return luxrl_status_macros_internal_status;                        \
    }                                                                    \
  } while (false)

#define ASSIGN_OR_RETURN(lhs, rexpr)                                     \
  LUXRL_ASSIGN_OR_RETURN_IMPL(                                           \
      LUXRL_STATUS_MACROS_CONCAT(luxrl_status_macros_internal_statusor_, \
                                 __LINE__),                              \
      lhs, rexpr)

#define LUXRL_ASSIGN_OR_RETURN_IMPL(statusor, lhs, rexpr) \
  auto statusor = (rexpr);                                \
  if (ABSL_PREDICT_FALSE(!statusor.ok())) {               \
    return std::move(statusor).status();                  \
  }                                                       \
  lhs = *std::move(statusor)

#endif  // LUXRL_COMMON_UTIL_STATUS_MACROS_H_
