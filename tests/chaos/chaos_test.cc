// The short chaos run of CI: luxrl_chaos for 1.5 minutes (after the first
// update) with an actor killed every ~12 s, the learner and the league once
// each; it must pass every check it makes (tests/chaos/chaos_main.cc).
#include <string>

#include "absl/strings/str_cat.h"
#include "common/lux/testing/gzip_files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::Subprocess;
using ::testing::HasSubstr;

TEST(ChaosTest, ShortRunSurvivesKillsOfEveryRole) {
  lux::testing::ScopedTestFolder scoped;
  std::unique_ptr<Subprocess> chaos = Subprocess::Start(
      {LUXRL_CHAOS_BIN, "--dir", scoped.path() + "/chaos", "--minutes", "1.5",
       "--seed", "7", "--actors", "3", "--actor_kill_every", "12"});
  ASSERT_NE(chaos, nullptr);
  // Bounded by ctest's TIMEOUT (the program's own phases are bounded too).
  const ProcessResult result = chaos->Wait();
  EXPECT_EQ(result.exit_code, 0) << result;
  EXPECT_THAT(result.out, HasSubstr("data lost (acknowledged items): 0"))
      << result;
  EXPECT_THAT(result.out, HasSubstr("OK: every check held")) << result;
  std::printf("%s\n", result.out.c_str());
}

}  // namespace
}  // namespace luxrl
