// Fuzz target: the run configuration as users write it: text-format
// RunConfig, then --set overrides (input lines that start with "--set "),
// then validation and everything a process derives from a valid config
// (env, model shape, league settings, hashes, the text written back).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/util/check.h"
#include "proto/config.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::string text;
  std::vector<std::string> overrides;
  size_t start = 0;
  while (start <= input.size()) {
    size_t end = input.find('\n', start);
    if (end == std::string_view::npos) end = input.size();
    const std::string_view line = input.substr(start, end - start);
    if (line.substr(0, 6) == "--set ") {
      overrides.emplace_back(line.substr(6));
    } else {
      text.append(line);
      text.push_back('\n');
    }
    start = end + 1;
  }
  luxrl::proto::RunConfig config;
  if (!luxrl::config::ParseTextConfig(text, "fuzz", config).ok()) return 0;
  luxrl::config::ApplyOverrides(overrides, config).IgnoreError();
  if (!luxrl::config::ValidateRunConfig(config).ok()) return 0;
  luxrl::config::BatchedEnvConfigOf(config).IgnoreError();
  luxrl::config::ModelShapeOf(config).IgnoreError();
  luxrl::config::LeagueConfigOf(config).IgnoreError();
  luxrl::config::SamplerConfigOf(config).IgnoreError();
  luxrl::config::ConfigHash(config);
  luxrl::config::ModelFingerprint(config);
  luxrl::config::EvaluationAnchors(config);
  // The text a run writes to its folder reads back as the same config.
  luxrl::proto::RunConfig back;
  LUXRL_CHECK(luxrl::config::ParseTextConfig(
                  luxrl::config::ToTextConfig(config), "back", back)
                  .ok());
  LUXRL_CHECK(luxrl::config::ConfigHash(back) ==
              luxrl::config::ConfigHash(config));
  return 0;
}
