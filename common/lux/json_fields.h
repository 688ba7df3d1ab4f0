// Typed reads of the members of JSON objects that come from files (traces,
// map corpora), so that a wrong-typed field is an error that says where,
// never an nlohmann::json exception. Errors are InvalidArgument:
//   "<where>: no <object>.<key>"
//   "<where>: <object> is not an object: <value>"
//   "<where>: <object>.<key> is not an integer: <value>"
// ("<where>: " is left out when `where` is empty, "<object>." for members of
// the top level; values are cut to 40 characters).
#ifndef LUXRL_COMMON_LUX_JSON_FIELDS_H_
#define LUXRL_COMMON_LUX_JSON_FIELDS_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"

namespace luxrl::lux {

// Where an object is: the place in the input (e.g. "FILE line 3", or "")
// and its dotted name ("" for the top level, "rewards").
struct JsonPlace {
  std::string where;
  std::string object;
};

// `value` as JSON text for a message, cut to 40 characters.
std::string ShortJson(const nlohmann::ordered_json& value);

absl::StatusOr<const nlohmann::ordered_json*> JsonMember(
    const nlohmann::ordered_json& obj, const JsonPlace& place, const char* key);
absl::StatusOr<int64_t> JsonIntMember(const nlohmann::ordered_json& obj,
                                      const JsonPlace& place, const char* key);
absl::StatusOr<bool> JsonBoolMember(const nlohmann::ordered_json& obj,
                                    const JsonPlace& place, const char* key);
absl::StatusOr<std::string> JsonStringMember(const nlohmann::ordered_json& obj,
                                             const JsonPlace& place,
                                             const char* key);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_JSON_FIELDS_H_
