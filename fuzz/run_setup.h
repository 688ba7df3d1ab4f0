// What the segment and planes fuzz targets replay against: the default run
// config's spec (planes, 48x48) and step options, as a learner has them.
#ifndef LUXRL_FUZZ_RUN_SETUP_H_
#define LUXRL_FUZZ_RUN_SETUP_H_

#include <string>

#include "common/lux/config.h"
#include "common/rl/game_step.h"
#include "common/rl/spec.h"

namespace luxrl::fuzz {

struct RunSetup {
  rl::Spec spec;
  rl::GameStepOptions step_options;
  lux::EnvConfig env;
  std::string model_fingerprint;
};

// Built on first use from the default RunConfig; never destroyed.
const RunSetup& DefaultRun();

}  // namespace luxrl::fuzz

#endif  // LUXRL_FUZZ_RUN_SETUP_H_
