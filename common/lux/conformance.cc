#include "common/lux/conformance.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/lux/action_json.h"
#include "common/lux/game.h"
#include "common/lux/obs_json.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

std::string Short(const Json& j) {
  std::string s = j.dump();
  if (s.size() > 160) s = s.substr(0, 157) + "...";
  return s;
}

int TypeClass(const Json& j) {
  if (j.is_number_integer()) return 1;  // signed and unsigned alike
  if (j.is_number_float()) return 2;
  return 10 + static_cast<int>(j.type());
}

}  // namespace

std::optional<std::string> FirstJsonDifference(const Json& expected,
                                               const Json& actual,
                                               const std::string& path) {
  const std::string here = path.empty() ? "<root>" : path;
  if (TypeClass(expected) != TypeClass(actual)) {
    return absl::StrCat(here, ": expected ", Short(expected), ", got ",
                        Short(actual));
  }
  if (expected.is_object()) {
    auto e = expected.begin();
    auto a = actual.begin();
    for (; e != expected.end() && a != actual.end(); ++e, ++a) {
      const std::string child =
          path.empty() ? e.key() : absl::StrCat(path, ".", e.key());
      if (e.key() != a.key()) {
        if (!actual.contains(e.key())) return absl::StrCat(child, ": missing");
        if (!expected.contains(a.key())) {
          return absl::StrCat(
              path.empty() ? a.key() : absl::StrCat(path, ".", a.key()),
              ": unexpected key");
        }
        return absl::StrCat(here, ": key order differs at ", e.key(), " vs ",
                            a.key());
      }
      if (auto d = FirstJsonDifference(e.value(), a.value(), child)) return d;
    }
    if (e != expected.end()) {
      return absl::StrCat(
          path.empty() ? e.key() : absl::StrCat(path, ".", e.key()),
          ": missing");
    }
    if (a != actual.end()) {
      return absl::StrCat(
          path.empty() ? a.key() : absl::StrCat(path, ".", a.key()),
          ": unexpected key");
    }
    return std::nullopt;
  }
  if (expected.is_array()) {
    if (expected.size() != actual.size()) {
      return absl::StrCat(here, ": expected ", expected.size(),
                          " elements, got ", actual.size(), " (expected ",
                          Short(expected), ", got ", Short(actual), ")");
    }
    for (size_t i = 0; i < expected.size(); ++i) {
      if (auto d = FirstJsonDifference(expected[i], actual[i],
                                       absl::StrCat(path, "[", i, "]"))) {
        return d;
      }
    }
    return std::nullopt;
  }
  if (expected != actual) {
    return absl::StrCat(here, ": expected ", Short(expected), ", got ",
                        Short(actual));
  }
  return std::nullopt;
}

TraceCheckResult CheckTrace(const Trace& trace) {
  TraceCheckResult result;
  absl::StatusOr<Game> game =
      GameFromObservation(trace.initial_obs, trace.config);
  if (!game.ok()) {
    result.mismatch =
        absl::StrCat("t=0: cannot build the game: ", game.status().message());
    return result;
  }
  if (auto d = FirstJsonDifference(trace.initial_obs,
                                   FullObservation(game->state()))) {
    result.mismatch = "t=0: " + *d;
    return result;
  }
  const int n = trace.initial_obs["board"]["factories_per_team"].get<int>();
  Json previous_full = trace.initial_obs;
  for (const TraceStep& step : trace.steps) {
    const int main_turn = step.t - 2 * n - 2;
    const std::string where =
        main_turn >= 0
            ? absl::StrCat("t=", step.t, " (main turn ", main_turn, ")")
        : step.t == 1 ? absl::StrCat("t=1 (bid)")
                      : absl::StrCat("t=", step.t, " (placement)");
    absl::StatusOr<Json> expected_full = ApplyChangeObservation(
        previous_full, step.delta_obs, trace.config.map_size);
    // (previous_full is still needed below for the delta comparison, so it is
    // copied here.)
    if (!expected_full.ok()) {
      result.mismatch = absl::StrCat(
          where, ": bad recorded delta: ", expected_full.status().message());
      return result;
    }
    absl::StatusOr<JointAction> actions =
        JointActionFromJson(step.actions, game->phase(), trace.config);
    if (!actions.ok()) {
      result.mismatch =
          absl::StrCat(where, ": bad actions: ", actions.status().message());
      return result;
    }
    const StepResult r = game->Step(*actions);
    if (game->state().env_steps != step.t) {
      result.mismatch = absl::StrCat(where, ": env_steps: expected ", step.t,
                                     ", got ", game->state().env_steps);
      return result;
    }
    Json full = FullObservation(game->state());
    if (auto d = FirstJsonDifference(*expected_full, full)) {
      result.mismatch = absl::StrCat(where, ": ", *d);
      return result;
    }
    const Json delta =
        ChangeObservationFromFull(std::move(full), previous_full);
    if (auto d = FirstJsonDifference(step.delta_obs, delta)) {
      result.mismatch = absl::StrCat(where, ": delta observation: ", *d);
      return result;
    }
    for (int p = 0; p < 2; ++p) {
      if (r.rewards[p] != step.rewards[p]) {
        result.mismatch =
            absl::StrCat(where, ": rewards.player_", p, ": expected ",
                         step.rewards[p], ", got ", r.rewards[p]);
        return result;
      }
      if (r.done != step.dones[p]) {
        result.mismatch =
            absl::StrCat(where, ": dones.player_", p, ": expected ",
                         step.dones[p] ? "true" : "false", ", got ",
                         r.done ? "true" : "false");
        return result;
      }
    }
    previous_full = std::move(*expected_full);
    result.steps_checked += 1;
  }
  result.ok = true;
  return result;
}

}  // namespace luxrl::lux
