# An actor's opponents drawn from a league_server.
luxrl_cc_library(
  NAME actor_league_opponents
  SRCS league_opponents.cc
  HDRS league_opponents.h
  DEPS rollout_worker nn_policy league_client league_pfsp luxrl_league_proto
       luxrl_clock absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME actor_test
  SRCS league_opponents_test.cc
  DEPS actor_league_opponents league_server_lib league_test_util
       luxrl_status_matchers
  TIMEOUT 300
)
