// Transitional: the pool is league/league.h (class League), its file system
// common/util/file_system.h. Include those; this header goes once the last
// includer outside league/ (common/config/run_config.h, learner/trainer.h)
// has moved.
#ifndef LUXRL_LEAGUE_POOL_H_
#define LUXRL_LEAGUE_POOL_H_

#include "league/league.h"

#endif  // LUXRL_LEAGUE_POOL_H_
