#include "fuzz/run_setup.h"

#include "common/config/run_config.h"
#include "common/util/check.h"

namespace luxrl::fuzz {

const RunSetup& DefaultRun() {
  static const RunSetup* const setup = [] {
    absl::StatusOr<proto::RunConfig> config = config::LoadRunConfig("", {});
    LUXRL_CHECK(config.ok());
    absl::StatusOr<rl::BatchedEnvConfig> env =
        config::BatchedEnvConfigOf(*config);
    LUXRL_CHECK(env.ok());
    absl::StatusOr<rl::Spec> spec =
        rl::Spec::Create(env->env.map_size, env->features, env->actions);
    LUXRL_CHECK(spec.ok());
    rl::GameStepOptions options;
    options.decode = env->decode;
    options.masks = env->masks;
    options.curriculum = env->curriculum;
    return new RunSetup{*spec, options, env->env,
                        config::ModelFingerprint(*config)};
  }();
  return *setup;
}

}  // namespace luxrl::fuzz
