#include "common/util/testing/shared_data.h"

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

#ifndef LUXRL_SHARED_DIR_DEFAULT
#error \
    "LUXRL_SHARED_DIR_DEFAULT must be defined (see common/util/CMakeLists.txt)"
#endif

namespace luxrl::shared_data {

std::string SharedDir() {
  const char* env = std::getenv("LUXRL_SHARED_DIR");
  std::string dir = (env != nullptr && *env != '\0')
                        ? std::string(env)
                        : std::string(LUXRL_SHARED_DIR_DEFAULT);
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  return dir;
}

std::string SharedPath(const std::string& relative) {
  return SharedDir() + "/" + relative;
}

bool SharedDataRequired() {
  const char* env = std::getenv("LUXRL_REQUIRE_SHARED");
  return env != nullptr && *env != '\0' && std::string(env) != "0";
}

std::string MissingSharedDataMessage(const std::string& what) {
  std::string message =
      what + " (shared data absent; set LUXRL_SHARED_DIR to the shared folder)";
  if (SharedDataRequired()) {
    message += "; failing because LUXRL_REQUIRE_SHARED is set";
  }
  return message;
}

bool SharedPathExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

}  // namespace luxrl::shared_data
