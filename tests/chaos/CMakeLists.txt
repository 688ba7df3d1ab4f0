# luxrl_chaos: a local run under kill -9 of actors, the learner and the
# league, and its checks (chaos_main.cc); deploy/chaos.sh runs it, and
# chaos_test runs a short version in CI.
luxrl_cc_binary(
  NAME luxrl_chaos
  SRCS chaos_main.cc
  DEPS league_client luxrl_net trajectory_segment absl::strings
       absl::str_format
)
target_compile_definitions(luxrl_chaos PRIVATE
  "LEAGUE_SERVER_BIN=\"$<TARGET_FILE:league_server>\""
  "LEARNER_BIN=\"$<TARGET_FILE:learner>\""
  "ACTOR_BIN=\"$<TARGET_FILE:actor>\"")
add_dependencies(luxrl_chaos league_server learner actor)

luxrl_cc_test(
  NAME chaos_test
  SRCS chaos_test.cc
  DEPS luxrl_subprocess_testing lux_gzip_testing absl::strings
  LABELS process
  TIMEOUT 600
)
target_compile_definitions(chaos_test PRIVATE
  "LUXRL_CHAOS_BIN=\"$<TARGET_FILE:luxrl_chaos>\"")
add_dependencies(chaos_test luxrl_chaos)
