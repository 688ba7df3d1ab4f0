// Replays a recorded trace through the C++ engine and compares the complete
// state after every step with the official engine's (units with
// cargo/power/queues, factories, teams, every board layer, step counters,
// rewards, dones), plus the delta observation text.
#ifndef LUXRL_COMMON_LUX_CONFORMANCE_H_
#define LUXRL_COMMON_LUX_CONFORMANCE_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "common/lux/trace.h"

namespace luxrl::lux {

struct TraceCheckResult {
  bool ok = false;
  int steps_checked = 0;
  // On mismatch: the step, the field and both values, e.g.
  // "t=57 (main turn 49): units.player_0.unit_12.power: expected 130, got 128".
  std::string mismatch;
};

TraceCheckResult CheckTrace(const Trace& trace);

// The first difference between two JSON values, as "path: expected X, got Y".
// Strict: integers, floats and booleans are distinct types, and object keys
// must appear in the same order.
std::optional<std::string> FirstJsonDifference(
    const nlohmann::ordered_json& expected,
    const nlohmann::ordered_json& actual, const std::string& path = "");

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_CONFORMANCE_H_
