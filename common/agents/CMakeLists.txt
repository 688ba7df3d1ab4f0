# Scripted agents and games between agents (evaluation; torch-free).
luxrl_cc_library(
  NAME agents_scripted
  SRCS scripted_agent.cc
  HDRS scripted_agent.h
  DEPS rl_actions rl_placement rl_spec lux_engine luxrl_check absl::status
       absl::statusor absl::strings
)

luxrl_cc_library(
  NAME agents_match
  SRCS match.cc
  HDRS match.h
  DEPS agents_scripted lux_engine lux_mapgen absl::statusor
)

luxrl_cc_test(
  NAME agents_test
  SRCS scripted_agent_test.cc match_test.cc
  DEPS agents_match agents_scripted luxrl_status_matchers
)

luxrl_cc_binary(
  NAME lux_match
  SRCS lux_match.cc
  DEPS agents_match agents_scripted absl::strings absl::str_format
)
