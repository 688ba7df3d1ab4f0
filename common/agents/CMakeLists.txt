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
  DEPS agents_scripted lux_engine lux_json lux_mapgen
       nlohmann_json::nlohmann_json absl::statusor
)

# Both ends of the kits' stdin/stdout protocol (torch-free).
luxrl_cc_library(
  NAME agents_kit_protocol
  SRCS kit_protocol.cc
  HDRS kit_protocol.h
  DEPS agents_scripted lux_engine lux_json nlohmann_json::nlohmann_json
       absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME agents_test
  SRCS scripted_agent_test.cc match_test.cc kit_protocol_test.cc encoded_agent_test.cc
  DEPS agents_kit_protocol agents_match agents_scripted lux_json
       luxrl_status_matchers
)



# A trained policy as an Agent (links torch).
luxrl_cc_library(
  NAME agents_policy
  SRCS policy_agent.cc
  HDRS policy_agent.h
  DEPS agents_scripted config_run nn_policy rl_actions rl_batched_env
       rl_features rl_placement rl_spec absl::strings
)

luxrl_cc_test(
  NAME agents_policy_test
  SRCS policy_agent_test.cc
  DEPS agents_match agents_policy config_run config_text lux_gzip_testing
       luxrl_status_matchers
)

luxrl_cc_binary(
  NAME lux_match
  SRCS lux_match.cc
  DEPS agents_kit_protocol agents_match agents_policy agents_scripted
       config_run config_run_args league_anchors league_client lux_render
       nn_policy luxrl_progress luxrl_event_writer absl::strings absl::str_format
)

luxrl_cc_binary(
  NAME lux_agent
  SRCS lux_agent.cc
  DEPS agents_kit_protocol agents_policy agents_scripted config_run
       config_run_args absl::strings
)
