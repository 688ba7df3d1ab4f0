// Reader for the conformance traces recorded with the official engine (format
// `lux-s2-trace/1`, see shared/conformance/lux/README.md): gzip JSON lines, a
// header, the step-0 full observation, then one line per env.step with the
// submitted actions, the official delta observation, rewards and dones.
#ifndef LUXRL_COMMON_LUX_TRACE_H_
#define LUXRL_COMMON_LUX_TRACE_H_

#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/config.h"

namespace luxrl::lux {

struct TraceStep {
  int t = 0;  // env_steps after the step
  nlohmann::ordered_json actions;
  nlohmann::ordered_json delta_obs;
  std::array<int64_t, 2> rewards = {};
  std::array<bool, 2> dones = {};
};

struct Trace {
  std::string path;
  nlohmann::ordered_json header;
  EnvConfig config;
  int64_t seed = 0;
  nlohmann::ordered_json initial_obs;
  std::vector<TraceStep> steps;
};

// Reads every line of a gzip (or plain) text file. NotFound when it cannot
// be opened; DataLoss naming the file when it is damaged or truncated (a
// gzip stream that ends early, even exactly at a line boundary).
absl::StatusOr<std::vector<std::string>> ReadGzipLines(const std::string& path);

// Reads and validates a trace file (format tag, header fields and their
// types, step numbering and the types of rewards and dones). Errors name
// the file and the line: DataLoss for a line that is no JSON object, a
// truncated file or a step count other than the header's; InvalidArgument
// for a missing or wrong-typed field.
absl::StatusOr<Trace> ReadTrace(const std::string& path);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_TRACE_H_
