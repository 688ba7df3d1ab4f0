#include "common/config/run_args.h"

namespace luxrl::config {

bool ConsumeFlag(int argc, char** argv, int& i, const std::string& name,
                 std::string* value, std::string* error) {
  const std::string arg = argv[i];
  if (arg == name) {
    if (i + 1 >= argc) {
      *error = name + " needs a value";
      return true;
    }
    *value = argv[++i];
    return true;
  }
  if (arg.rfind(name + "=", 0) == 0) {
    *value = arg.substr(name.size() + 1);
    return true;
  }
  return false;
}

bool ConsumeRunArg(int argc, char** argv, int& i, RunArgs& args,
                   std::string* error) {
  std::string value;
  if (ConsumeFlag(argc, argv, i, "--config", &value, error)) {
    args.config_path = value;
    return true;
  }
  if (ConsumeFlag(argc, argv, i, "--set", &value, error)) {
    if (error->empty()) args.overrides.push_back(value);
    return true;
  }
  return false;
}

}  // namespace luxrl::config
