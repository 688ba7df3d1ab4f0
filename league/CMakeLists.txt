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
  DEPS league_trueskill league_test_util luxrl_status_matchers
       nlohmann_json::nlohmann_json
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
  DEPS league_pool league_test_util luxrl_status_matchers
)

luxrl_cc_library(
  NAME league_service
  SRCS service.cc
  HDRS service.h
  DEPS league_pool luxrl_proto luxrl_status absl::status absl::statusor
       absl::strings absl::time
)

luxrl_cc_library(
  NAME league_net
  SRCS server.cc client.cc
  HDRS server.h client.h
  DEPS league_service luxrl_net
)

luxrl_cc_library(
  NAME league_ctl_lib
  SRCS ctl.cc
  HDRS ctl.h
  DEPS league_net absl::flags absl::strings
)

# Test-only helpers for league's tests: temp folders, a forwarding file
# system, the TrueSkill reference vectors and a server on a thread.
luxrl_cc_library(
  NAME league_test_util
  SRCS testing/league_test_util.cc
  HDRS testing/league_test_util.h
  DEPS league_net league_trueskill league_pool luxrl_status_matchers
       nlohmann_json::nlohmann_json GTest::gtest absl::status absl::statusor
       absl::strings
)
# The reference vectors' default folder, as luxrl_cc_test gives tests.
target_compile_definitions(league_test_util PRIVATE
                           "LUXRL_SHARED_DIR_DEFAULT=\"${LUXRL_SHARED_DIR}\"")

luxrl_cc_binary(
  NAME league_server
  SRCS server_main.cc
  DEPS league_net absl::flags absl::flags_parse absl::flags_usage
)

luxrl_cc_binary(
  NAME league_ctl
  SRCS ctl_main.cc
  DEPS league_ctl_lib
)

luxrl_cc_binary(
  NAME bench_league
  SRCS bench_league.cc
  DEPS league_net absl::flags absl::flags_parse
)

luxrl_cc_test(
  NAME league_server_test
  SRCS service_test.cc server_test.cc ctl_test.cc
  DEPS league_ctl_lib league_net league_test_util luxrl_status_matchers
  TIMEOUT 300
)
