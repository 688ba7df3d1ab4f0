#include "common/config/run_args.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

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

bool ConsumeIntFlag(int argc, char** argv, int& i, const std::string& name,
                    int64_t lo, int64_t hi, int64_t* value, std::string* error) {
  std::string text;
  if (!ConsumeFlag(argc, argv, i, name, &text, error)) return false;
  if (error->empty() && (!absl::SimpleAtoi(text, value) || *value < lo ||
                         *value > hi)) {
    *error = absl::StrCat(name, " needs a number in ", lo, "..", hi);
  }
  return true;
}

bool ConsumeDoubleFlag(int argc, char** argv, int& i, const std::string& name,
                       double lo, double hi, double* value,
                       std::string* error) {
  std::string text;
  if (!ConsumeFlag(argc, argv, i, name, &text, error)) return false;
  if (error->empty() && (!absl::SimpleAtod(text, value) || !(*value >= lo) ||
                         !(*value <= hi))) {
    *error = absl::StrCat(name, " needs a number in ", lo, "..", hi);
  }
  return true;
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
