// league_ctl: the command-line client of league_server (see league/ctl.h).
#include <iostream>
#include <string>
#include <vector>

#include "league/ctl.h"
#include "zmq.hpp"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  zmq::context_t context;
  return luxrl::league::RunLeagueCtl(args, std::cout, std::cerr, context);
}
