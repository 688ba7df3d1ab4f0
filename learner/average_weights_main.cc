// average_weights: the mean of several checkpoints' weights (a run's late
// iterates, e.g. a BC run's epochs) as one checkpoint of a run of its own,
// registered in that run's league (learner::WriteAveragedRun).
//
//   average_weights --out RUN_DIR [--config FILE] CKPT CKPT [CKPT...]
//
// Exit status: 0 written, 1 a member or the output failed, 2 usage.
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "learner/bc.h"

namespace {

constexpr char kUsage[] =
    "usage: average_weights --out RUN_DIR [--config FILE] CKPT CKPT "
    "[CKPT...]\n"
    "  Writes the mean of the checkpoints' weights (folders holding model.pt,\n"
    "  or model.pt files, of one model) as RUN_DIR/checkpoints/ckpt-00000000\n"
    "  with RUN_DIR/config.textproto, and registers it in RUN_DIR/league.\n"
    "  --config  the members' run config (default: the first member's run)\n";

}  // namespace

int main(int argc, char** argv) {
  std::string out, config_path;
  std::vector<std::string> members;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::cout << kUsage;
      return 0;
    }
    if (arg == "--out" || arg == "--config") {
      if (i + 1 >= argc) {
        std::cerr << "average_weights: " << arg << " needs a value\n" << kUsage;
        return 2;
      }
      (arg == "--out" ? out : config_path) = argv[++i];
    } else if (absl::StartsWith(arg, "--")) {
      std::cerr << "average_weights: unknown flag " << arg << "\n" << kUsage;
      return 2;
    } else {
      members.push_back(arg);
    }
  }
  if (out.empty() || members.size() < 2) {
    std::cerr << "average_weights: "
              << (out.empty() ? "--out is required"
                              : "name at least two checkpoints")
              << "\n"
              << kUsage;
    return 2;
  }
  if (absl::Status s = luxrl::learner::WriteAveragedRun(members, config_path,
                                                        out, &std::cout);
      !s.ok()) {
    std::cerr << "average_weights: " << s << "\n";
    return 1;
  }
  return 0;
}
