luxrl_cc_library(
  NAME league_trueskill
  SRCS trueskill.cc
  HDRS trueskill.h
  DEPS absl::status absl::statusor absl::strings
)

luxrl_cc_library(
  NAME league_pfsp
  SRCS payoff.cc sampling.cc
  HDRS payoff.h sampling.h
  DEPS league_trueskill
)

luxrl_cc_test(
  NAME league_trueskill_test
  SRCS trueskill_test.cc
  DEPS league_trueskill luxrl_status_matchers nlohmann_json::nlohmann_json
  LABELS conformance
)

luxrl_cc_test(
  NAME league_pfsp_test
  SRCS payoff_test.cc sampling_test.cc
  DEPS league_pfsp luxrl_status_matchers
)

luxrl_cc_library(
  NAME league_pool
  SRCS pool.cc sha256.cc
  HDRS pool.h sha256.h
  DEPS league_pfsp luxrl_status nlohmann_json::nlohmann_json ZLIB::ZLIB
       absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME league_pool_test
  SRCS pool_test.cc
  DEPS league_pool luxrl_status_matchers
)
