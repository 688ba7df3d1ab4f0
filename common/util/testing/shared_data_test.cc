#include "common/util/testing/shared_data.h"

#include <cstdlib>
#include <optional>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest-spi.h"
#include "gtest/gtest.h"

namespace luxrl::shared_data {
namespace {

using ::testing::HasSubstr;

// Sets (or, with nullopt, unsets) an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, std::optional<std::string> value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    Set(value);
  }
  ~ScopedEnv() { Set(old_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  void Set(const std::optional<std::string>& value) {
    if (value.has_value()) {
      setenv(name_, value->c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }
  const char* name_;
  std::optional<std::string> old_;
};

TEST(SharedDataTest, DefaultIsTheConfiguredAbsolutePath) {
  ScopedEnv dir("LUXRL_SHARED_DIR", std::nullopt);
  const std::string shared_dir = SharedDir();
  ASSERT_FALSE(shared_dir.empty());
  EXPECT_EQ(shared_dir.front(), '/');
  ScopedEnv empty("LUXRL_SHARED_DIR", "");
  EXPECT_EQ(SharedDir(), shared_dir);
}

TEST(SharedDataTest, EnvironmentOverridesTheDefault) {
  ScopedEnv dir("LUXRL_SHARED_DIR", "/data/shared//");
  EXPECT_EQ(SharedDir(), "/data/shared");
  EXPECT_EQ(SharedPath("conformance/lux"), "/data/shared/conformance/lux");
}

TEST(SharedDataTest, RequireModeIsOnForAnyValueButEmptyOrZero) {
  {
    ScopedEnv require("LUXRL_REQUIRE_SHARED", std::nullopt);
    EXPECT_FALSE(SharedDataRequired());
  }
  for (const char* off : {"", "0"}) {
    ScopedEnv require("LUXRL_REQUIRE_SHARED", off);
    EXPECT_FALSE(SharedDataRequired()) << "'" << off << "'";
  }
  for (const char* on : {"1", "yes"}) {
    ScopedEnv require("LUXRL_REQUIRE_SHARED", on);
    EXPECT_TRUE(SharedDataRequired()) << on;
  }
}

TEST(SharedDataTest, MessageNamesTheDataAndTheVariables) {
  ScopedEnv require("LUXRL_REQUIRE_SHARED", std::nullopt);
  const std::string message = MissingSharedDataMessage("map corpus");
  EXPECT_THAT(message, HasSubstr("map corpus"));
  EXPECT_THAT(message, HasSubstr("LUXRL_SHARED_DIR"));
  EXPECT_THAT(message, ::testing::Not(HasSubstr("LUXRL_REQUIRE_SHARED")));
  ScopedEnv on("LUXRL_REQUIRE_SHARED", "1");
  EXPECT_THAT(MissingSharedDataMessage("map corpus"),
              HasSubstr("LUXRL_REQUIRE_SHARED"));
}

// Runs the macro on a path that does not exist, in require mode.
void RequireMissingPath() {
  ScopedEnv on("LUXRL_REQUIRE_SHARED", "1");
  LUXRL_SKIP_OR_FAIL_IF_MISSING("/nonexistent/luxrl-shared", "test data");
  ADD_FAILURE() << "not reached";
}

TEST(SharedDataTest, RequireModeTurnsTheSkipIntoAFailure) {
  EXPECT_FATAL_FAILURE(RequireMissingPath(),
                       "test data not found at /nonexistent/luxrl-shared");
}

TEST(SharedDataTest, PresentDataNeitherSkipsNorFails) {
  ScopedEnv on("LUXRL_REQUIRE_SHARED", "1");
  LUXRL_SKIP_OR_FAIL_IF(false, "never");
  LUXRL_SKIP_OR_FAIL_IF_MISSING(::testing::TempDir(), "the temp folder");
  SUCCEED();
}

}  // namespace
}  // namespace luxrl::shared_data
