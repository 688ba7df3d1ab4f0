// Games the fuzz targets act on: one in each phase (a fresh game before the
// bid, one in placement, one in the main phase with robots of both teams),
// made once per process from a fixed map seed with the scripted ice_miner.
#ifndef LUXRL_FUZZ_FUZZ_GAMES_H_
#define LUXRL_FUZZ_FUZZ_GAMES_H_

#include "common/lux/game.h"

namespace luxrl::fuzz {

struct FuzzGames {
  lux::Game bid, placement, main;
};

// Built on first use; never destroyed. Aborts if the fixed map fails.
const FuzzGames& Games();

}  // namespace luxrl::fuzz

#endif  // LUXRL_FUZZ_FUZZ_GAMES_H_
