#include "common/config/text_config.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"
#include "common/util/strings.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/io/tokenizer.h"
#include "google/protobuf/message.h"
#include "google/protobuf/text_format.h"

namespace luxrl::config {
namespace {

using ::luxrl::util::Sv;

using google::protobuf::Descriptor;
using google::protobuf::EnumValueDescriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

// The Debian Abseil build does not alias absl::string_view to std's.

std::string_view Trim(std::string_view s) {
  while (!s.empty() && absl::ascii_isspace(static_cast<unsigned char>(s[0]))) {
    s.remove_prefix(1);
  }
  while (!s.empty() &&
         absl::ascii_isspace(static_cast<unsigned char>(s.back()))) {
    s.remove_suffix(1);
  }
  return s;
}

// Records every error as "<name>:<line>:<column>: <message>" (1-based).
class CollectingErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  explicit CollectingErrorCollector(std::string name)
      : name_(std::move(name)) {}

  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    if (line < 0) {
      errors_.push_back(absl::StrCat(name_, ": ", message));
    } else {
      errors_.push_back(
          absl::StrCat(name_, ":", line + 1, ":", column + 1, ": ", message));
    }
  }

  const std::vector<std::string>& errors() const { return errors_; }

 private:
  std::string name_;
  std::vector<std::string> errors_;
};

std::string KnownFields(const Descriptor& descriptor) {
  std::vector<std::string> names;
  names.reserve(descriptor.field_count());
  for (int i = 0; i < descriptor.field_count(); ++i) {
    names.push_back(descriptor.field(i)->name());
  }
  return names.empty() ? std::string("(none)") : absl::StrJoin(names, ", ");
}

std::string TypeName(const FieldDescriptor& field) {
  if (field.cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
    return field.message_type()->full_name();
  }
  if (field.cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
    return field.enum_type()->full_name();
  }
  return field.type_name();
}

// One parsed element of a scalar field.
struct EnumNumber {
  int number = 0;
};
using Scalar = std::variant<int32_t, int64_t, uint32_t, uint64_t, double, float,
                            bool, std::string, EnumNumber>;

template <typename Int>
absl::Status ParseInt(std::string_view text, const std::string& path,
                      const char* type, Scalar& out) {
  Int value = 0;
  if (!absl::SimpleAtoi(Sv(text), &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": '", std::string(text), "' is not ", type,
                     " (an integer in ", std::numeric_limits<Int>::min(), "..",
                     std::numeric_limits<Int>::max(), ")"));
  }
  out = value;
  return absl::OkStatus();
}

absl::Status ParseScalar(const FieldDescriptor& field, std::string_view text,
                         const std::string& path, Scalar& out) {
  switch (field.cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      return ParseInt<int32_t>(text, path, "an int32", out);
    case FieldDescriptor::CPPTYPE_INT64:
      return ParseInt<int64_t>(text, path, "an int64", out);
    case FieldDescriptor::CPPTYPE_UINT32:
      return ParseInt<uint32_t>(text, path, "a uint32", out);
    case FieldDescriptor::CPPTYPE_UINT64:
      return ParseInt<uint64_t>(text, path, "a uint64", out);
    case FieldDescriptor::CPPTYPE_DOUBLE: {
      double value = 0;
      if (!absl::SimpleAtod(Sv(text), &value) || !std::isfinite(value)) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ": '", std::string(text), "' is not a finite double"));
      }
      out = value;
      return absl::OkStatus();
    }
    case FieldDescriptor::CPPTYPE_FLOAT: {
      float value = 0;
      if (!absl::SimpleAtof(Sv(text), &value) || !std::isfinite(value)) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ": '", std::string(text), "' is not a finite float"));
      }
      out = value;
      return absl::OkStatus();
    }
    case FieldDescriptor::CPPTYPE_BOOL:
      if (text == "true" || text == "1") {
        out = true;
      } else if (text == "false" || text == "0") {
        out = false;
      } else {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": '", std::string(text),
                         "' is not a bool (true, false, 1 or 0)"));
      }
      return absl::OkStatus();
    case FieldDescriptor::CPPTYPE_STRING:
      out = std::string(text);
      return absl::OkStatus();
    case FieldDescriptor::CPPTYPE_ENUM: {
      const EnumValueDescriptor* value =
          field.enum_type()->FindValueByName(std::string(text));
      if (value == nullptr) {
        std::vector<std::string> names;
        for (int i = 0; i < field.enum_type()->value_count(); ++i) {
          names.push_back(field.enum_type()->value(i)->name());
        }
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": '", std::string(text), "' is not a value of ",
                         field.enum_type()->full_name(),
                         "; known values: ", absl::StrJoin(names, ", ")));
      }
      out = EnumNumber{value->number()};
      return absl::OkStatus();
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": is a message (", TypeName(field),
                   "), not a scalar; set one of its fields: ",
                   KnownFields(*field.message_type())));
}

void SetScalar(Message& message, const FieldDescriptor& field,
               const Scalar& value) {
  const Reflection& r = *message.GetReflection();
  switch (field.cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      r.SetInt32(&message, &field, std::get<int32_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_INT64:
      r.SetInt64(&message, &field, std::get<int64_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_UINT32:
      r.SetUInt32(&message, &field, std::get<uint32_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_UINT64:
      r.SetUInt64(&message, &field, std::get<uint64_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_DOUBLE:
      r.SetDouble(&message, &field, std::get<double>(value));
      break;
    case FieldDescriptor::CPPTYPE_FLOAT:
      r.SetFloat(&message, &field, std::get<float>(value));
      break;
    case FieldDescriptor::CPPTYPE_BOOL:
      r.SetBool(&message, &field, std::get<bool>(value));
      break;
    case FieldDescriptor::CPPTYPE_STRING:
      r.SetString(&message, &field, std::get<std::string>(value));
      break;
    case FieldDescriptor::CPPTYPE_ENUM:
      r.SetEnumValue(&message, &field, std::get<EnumNumber>(value).number);
      break;
    case FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
}

void AddScalar(Message& message, const FieldDescriptor& field,
               const Scalar& value) {
  const Reflection& r = *message.GetReflection();
  switch (field.cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      r.AddInt32(&message, &field, std::get<int32_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_INT64:
      r.AddInt64(&message, &field, std::get<int64_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_UINT32:
      r.AddUInt32(&message, &field, std::get<uint32_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_UINT64:
      r.AddUInt64(&message, &field, std::get<uint64_t>(value));
      break;
    case FieldDescriptor::CPPTYPE_DOUBLE:
      r.AddDouble(&message, &field, std::get<double>(value));
      break;
    case FieldDescriptor::CPPTYPE_FLOAT:
      r.AddFloat(&message, &field, std::get<float>(value));
      break;
    case FieldDescriptor::CPPTYPE_BOOL:
      r.AddBool(&message, &field, std::get<bool>(value));
      break;
    case FieldDescriptor::CPPTYPE_STRING:
      r.AddString(&message, &field, std::get<std::string>(value));
      break;
    case FieldDescriptor::CPPTYPE_ENUM:
      r.AddEnumValue(&message, &field, std::get<EnumNumber>(value).number);
      break;
    case FieldDescriptor::CPPTYPE_MESSAGE:
      break;
  }
}

// `open` holds the message types being filled (so a recursive type is only
// descended into where its messages are already present).
void MaterializeDefaultsImpl(Message& message,
                             std::vector<const Descriptor*>& open) {
  const Descriptor& descriptor = *message.GetDescriptor();
  open.push_back(&descriptor);
  const Reflection& r = *message.GetReflection();
  for (int i = 0; i < descriptor.field_count(); ++i) {
    const FieldDescriptor& field = *descriptor.field(i);
    if (field.is_repeated()) {
      if (field.cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
        for (int k = 0; k < r.FieldSize(message, &field); ++k) {
          MaterializeDefaultsImpl(
              *r.MutableRepeatedMessage(&message, &field, k), open);
        }
      }
      continue;
    }
    // Members of a oneof are left alone: setting one clears the others.
    if (field.containing_oneof() != nullptr) {
      if (field.cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE &&
          r.HasField(message, &field)) {
        MaterializeDefaultsImpl(*r.MutableMessage(&message, &field), open);
      }
      continue;
    }
    if (field.cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
      const bool recursive = std::find(open.begin(), open.end(),
                                       field.message_type()) != open.end();
      if (!recursive || r.HasField(message, &field)) {
        MaterializeDefaultsImpl(*r.MutableMessage(&message, &field), open);
      }
      continue;
    }
    if (!field.has_presence() || r.HasField(message, &field)) continue;
    switch (field.cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
        r.SetInt32(&message, &field, field.default_value_int32());
        break;
      case FieldDescriptor::CPPTYPE_INT64:
        r.SetInt64(&message, &field, field.default_value_int64());
        break;
      case FieldDescriptor::CPPTYPE_UINT32:
        r.SetUInt32(&message, &field, field.default_value_uint32());
        break;
      case FieldDescriptor::CPPTYPE_UINT64:
        r.SetUInt64(&message, &field, field.default_value_uint64());
        break;
      case FieldDescriptor::CPPTYPE_DOUBLE:
        r.SetDouble(&message, &field, field.default_value_double());
        break;
      case FieldDescriptor::CPPTYPE_FLOAT:
        r.SetFloat(&message, &field, field.default_value_float());
        break;
      case FieldDescriptor::CPPTYPE_BOOL:
        r.SetBool(&message, &field, field.default_value_bool());
        break;
      case FieldDescriptor::CPPTYPE_STRING:
        r.SetString(&message, &field, field.default_value_string());
        break;
      case FieldDescriptor::CPPTYPE_ENUM:
        r.SetEnum(&message, &field, field.default_value_enum());
        break;
      case FieldDescriptor::CPPTYPE_MESSAGE:
        break;
    }
  }
  open.pop_back();
}

}  // namespace

absl::Status ParseTextConfig(std::string_view text, std::string_view name,
                             google::protobuf::Message& message) {
  message.Clear();
  CollectingErrorCollector errors{std::string(name)};
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  const bool ok = parser.ParseFromString(std::string(text), &message);
  if (ok && errors.errors().empty()) return absl::OkStatus();
  message.Clear();
  if (errors.errors().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(std::string(name), ": not a valid text-format ",
                     message.GetDescriptor()->full_name()));
  }
  return absl::InvalidArgumentError(absl::StrJoin(errors.errors(), "\n"));
}

absl::Status ReadTextConfig(const std::string& path,
                            google::protobuf::Message& message) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int error = errno;
    return absl::ErrnoToStatus(error,
                               absl::StrCat("cannot open config '", path, "'"));
  }
  std::string text;
  char buffer[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, buffer, sizeof(buffer));
    if (n < 0) {
      const int error = errno;
      if (error == EINTR) continue;
      ::close(fd);
      return absl::ErrnoToStatus(
          error, absl::StrCat("cannot read config '", path, "'"));
    }
    if (n == 0) break;
    text.append(buffer, static_cast<size_t>(n));
  }
  ::close(fd);
  return ParseTextConfig(text, path, message);
}

absl::Status ApplyOverride(std::string_view assignment,
                           google::protobuf::Message& message) {
  const std::string quoted =
      absl::StrCat("override '", std::string(assignment), "': ");
  const size_t eq = assignment.find('=');
  if (eq == std::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(quoted, "expected FIELD.PATH=VALUE"));
  }
  const std::string_view path = Trim(assignment.substr(0, eq));
  const std::string_view value = assignment.substr(eq + 1);
  if (path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(quoted, "empty field path"));
  }

  // Resolve the path on the descriptors first, so that a failed override
  // leaves `message` untouched.
  std::vector<const FieldDescriptor*> fields;
  const Descriptor* descriptor = message.GetDescriptor();
  std::string walked;
  std::string_view rest = path;
  while (true) {
    const size_t dot = rest.find('.');
    const std::string_view part =
        dot == std::string_view::npos ? rest : rest.substr(0, dot);
    if (descriptor == nullptr) {
      // The previous component was not a message.
      const FieldDescriptor& previous = *fields.back();
      return absl::InvalidArgumentError(absl::StrCat(
          quoted, walked, " is a ", previous.is_repeated() ? "repeated " : "",
          TypeName(previous), " field, not a message; it has no field '",
          std::string(part), "'"));
    }
    if (part.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          quoted, "empty component in field path '", std::string(path), "'"));
    }
    const FieldDescriptor* field =
        descriptor->FindFieldByName(std::string(part));
    const std::string here = walked.empty()
                                 ? std::string(part)
                                 : absl::StrCat(walked, ".", std::string(part));
    if (field == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(
          quoted, "unknown field '", here, "' (", descriptor->full_name(),
          " has no field '", std::string(part),
          "'); known fields: ", KnownFields(*descriptor)));
    }
    fields.push_back(field);
    walked = here;
    descriptor = field->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE &&
                         !field->is_repeated()
                     ? field->message_type()
                     : nullptr;
    if (dot == std::string_view::npos) break;
    rest = rest.substr(dot + 1);
  }

  const FieldDescriptor& leaf = *fields.back();
  if (leaf.cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
    if (leaf.is_repeated()) {
      return absl::InvalidArgumentError(
          absl::StrCat(quoted, walked, " is a repeated ", TypeName(leaf),
                       " field; overrides can only set scalar fields"));
    }
    return absl::InvalidArgumentError(
        absl::StrCat(quoted, walked, " is a message (", TypeName(leaf),
                     "), not a scalar; set one of its fields: ",
                     KnownFields(*leaf.message_type())));
  }

  std::vector<Scalar> values;
  if (leaf.is_repeated()) {
    // A comma-separated list replacing the contents; empty = clear.
    if (!Trim(value).empty()) {
      std::string_view items = value;
      while (true) {
        const size_t comma = items.find(',');
        const std::string_view item = Trim(
            comma == std::string_view::npos ? items : items.substr(0, comma));
        Scalar parsed;
        absl::Status status = ParseScalar(leaf, item, walked, parsed);
        if (!status.ok()) {
          return absl::InvalidArgumentError(
              absl::StrCat(quoted, status.message()));
        }
        values.push_back(std::move(parsed));
        if (comma == std::string_view::npos) break;
        items = items.substr(comma + 1);
      }
    }
  } else {
    Scalar parsed;
    absl::Status status = ParseScalar(leaf, value, walked, parsed);
    if (!status.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(quoted, status.message()));
    }
    values.push_back(std::move(parsed));
  }

  Message* target = &message;
  for (size_t i = 0; i + 1 < fields.size(); ++i) {
    target = target->GetReflection()->MutableMessage(target, fields[i]);
  }
  if (leaf.is_repeated()) {
    target->GetReflection()->ClearField(target, &leaf);
    for (const Scalar& v : values) AddScalar(*target, leaf, v);
  } else {
    SetScalar(*target, leaf, values.front());
  }
  return absl::OkStatus();
}

absl::Status ApplyOverrides(const std::vector<std::string>& assignments,
                            google::protobuf::Message& message) {
  for (const std::string& assignment : assignments) {
    absl::Status status = ApplyOverride(assignment, message);
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

std::string ToTextConfig(const google::protobuf::Message& message) {
  google::protobuf::TextFormat::Printer printer;
  std::string text;
  printer.PrintToString(message, &text);
  return text;
}

void MaterializeDefaults(google::protobuf::Message& message) {
  std::vector<const Descriptor*> open;
  MaterializeDefaultsImpl(message, open);
}

}  // namespace luxrl::config
