// Text-format protobuf configs: reading a file into a message with clear
// errors (file, line, column), and single-field overrides from flags by
// field path, e.g. "ppo.learning_rate=3e-4", "env.num_envs=16",
// "model.stage_channels=32,64" (a repeated field takes a comma-separated
// list and replaces its contents), "self_play.mixture=1:uniform",
// "ppo.norm_adv=false". Generic over any message (reflection).
#ifndef LUXRL_COMMON_CONFIG_TEXT_CONFIG_H_
#define LUXRL_COMMON_CONFIG_TEXT_CONFIG_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "google/protobuf/message.h"

namespace luxrl::config {

// Parses text format into `message` (cleared first, and left cleared on
// error). InvalidArgument with "<name>:<line>:<column>: <what>" (1-based;
// several errors one per line) for syntax errors, unknown fields, values of
// the wrong type or out of range, and a singular field given twice.
absl::Status ParseTextConfig(std::string_view text, std::string_view name,
                             google::protobuf::Message& message);
// Reads `path` and parses it (errors named by `path`). NotFound /
// PermissionDenied etc. (errno) for the file, naming it.
absl::Status ReadTextConfig(const std::string& path,
                            google::protobuf::Message& message);

// Applies one "path=value" override. InvalidArgument naming the problem: no
// '=', an unknown field (listing the fields of the message it looked in), a
// path through a non-message field, a value that does not parse for the
// field's type (ints strictly, with range checks; doubles finite; bools
// true/false/1/0; enums by name; strings as is). A repeated scalar field takes
// a comma-separated list (elements trimmed of spaces) that replaces its
// contents; an empty value clears it. Singular messages on the path are
// created. On error `message` is unchanged.
absl::Status ApplyOverride(std::string_view assignment,
                           google::protobuf::Message& message);
// Applies them in order and stops at the first error (the earlier ones stay
// applied).
absl::Status ApplyOverrides(const std::vector<std::string>& assignments,
                            google::protobuf::Message& message);

// The message as text format (for the run folder and logs). Only fields that
// are set are printed; see MaterializeDefaults for the effective config.
std::string ToTextConfig(const google::protobuf::Message& message);

// Sets every unset singular field (recursively, creating sub-messages) to its
// default, so that ToTextConfig prints the effective values and two messages
// that differ only in whether a default is spelled out become equal.
// Repeated fields and oneof members are left as they are; a message type is
// not created inside itself (recursive types stop where nothing is set).
void MaterializeDefaults(google::protobuf::Message& message);

}  // namespace luxrl::config

#endif  // LUXRL_COMMON_CONFIG_TEXT_CONFIG_H_
