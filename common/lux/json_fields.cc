#include "common/lux/json_fields.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

absl::Status Error(const JsonPlace& place, const std::string& what) {
  return absl::InvalidArgumentError(
      place.where.empty() ? what : absl::StrCat(place.where, ": ", what));
}

std::string MemberName(const JsonPlace& place, const char* key) {
  return place.object.empty() ? std::string(key)
                              : absl::StrCat(place.object, ".", key);
}

// The member as a T when `is_t` says it is one; `type` names T in errors.
template <typename T>
absl::StatusOr<T> TypedMember(const Json& obj, const JsonPlace& place,
                              const char* key, bool (Json::*is_t)() const,
                              const char* type) {
  ASSIGN_OR_RETURN(const Json* value, JsonMember(obj, place, key));
  if (!(value->*is_t)()) {
    return Error(place, absl::StrCat(MemberName(place, key), " is not ", type,
                                     ": ", ShortJson(*value)));
  }
  return value->get<T>();
}

}  // namespace

std::string ShortJson(const Json& value) {
  std::string text = value.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

absl::StatusOr<const Json*> JsonMember(const Json& obj, const JsonPlace& place,
                                       const char* key) {
  if (!obj.is_object()) {
    return Error(place,
                 absl::StrCat(place.object.empty() ? "the line" : place.object,
                              " is not an object: ", ShortJson(obj)));
  }
  const auto it = obj.find(key);
  if (it == obj.end()) {
    return Error(place, absl::StrCat("no ", MemberName(place, key)));
  }
  return &*it;
}

absl::StatusOr<int64_t> JsonIntMember(const Json& obj, const JsonPlace& place,
                                      const char* key) {
  return TypedMember<int64_t>(obj, place, key, &Json::is_number_integer,
                              "an integer");
}

absl::StatusOr<bool> JsonBoolMember(const Json& obj, const JsonPlace& place,
                                    const char* key) {
  return TypedMember<bool>(obj, place, key, &Json::is_boolean, "a boolean");
}

absl::StatusOr<std::string> JsonStringMember(const Json& obj,
                                             const JsonPlace& place,
                                             const char* key) {
  return TypedMember<std::string>(obj, place, key, &Json::is_string,
                                  "a string");
}

}  // namespace luxrl::lux
