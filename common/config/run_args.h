// Command-line arguments shared by the run's programs (train_local, learner,
// actor): --config FILE and --set FIELD=VALUE (also as --config=FILE and
// --set=FIELD=VALUE).
#ifndef LUXRL_COMMON_CONFIG_RUN_ARGS_H_
#define LUXRL_COMMON_CONFIG_RUN_ARGS_H_

#include <cstdint>
#include <string>
#include <vector>

namespace luxrl::config {

struct RunArgs {
  std::string config_path;
  std::vector<std::string> overrides;
};

// Whether argv[i] is one of the shared arguments; if so it is consumed into
// `args` (with its value: i advances past it). A missing value sets *error.
bool ConsumeRunArg(int argc, char** argv, int& i, RunArgs& args,
                   std::string* error);

// The value of argv[i]'s flag `name`: "--name VALUE" (i advances) or
// "--name=VALUE". Returns false if argv[i] is not that flag; a missing value
// sets *error.
bool ConsumeFlag(int argc, char** argv, int& i, const std::string& name,
                 std::string* value, std::string* error);

// The same for a number in [lo, hi]; a value that is not one sets *error
// ("NAME needs a number in LO..HI").
bool ConsumeIntFlag(int argc, char** argv, int& i, const std::string& name,
                    int64_t lo, int64_t hi, int64_t* value, std::string* error);
bool ConsumeDoubleFlag(int argc, char** argv, int& i, const std::string& name,
                       double lo, double hi, double* value, std::string* error);

}  // namespace luxrl::config

#endif  // LUXRL_COMMON_CONFIG_RUN_ARGS_H_
