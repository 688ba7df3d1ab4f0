luxrl_cc_library(
  NAME rl_spec
  SRCS spec.cc
  HDRS spec.h
  DEPS absl::status absl::statusor absl::strings
)

luxrl_cc_library(
  NAME rl_features
  SRCS features.cc
  HDRS features.h
  DEPS rl_spec lux_engine
)

luxrl_cc_library(
  NAME rl_actions
  SRCS actions.cc
  HDRS actions.h
  DEPS rl_spec lux_engine
)

luxrl_cc_library(
  NAME rl_reward
  SRCS reward.cc
  HDRS reward.h
  DEPS lux_engine
)

luxrl_cc_library(
  NAME rl_placement
  SRCS placement.cc
  HDRS placement.h
  DEPS lux_engine
)

find_package(Threads REQUIRED)
luxrl_cc_library(
  NAME rl_batched_env
  SRCS batched_env.cc game_step.cc
  HDRS batched_env.h game_step.h
  DEPS rl_features rl_actions rl_reward rl_placement lux_mapgen luxrl_seed
       Threads::Threads
)

luxrl_cc_test(
  NAME rl_features_test
  SRCS spec_test.cc features_test.cc
  DEPS rl_features lux_testing luxrl_status_matchers
)

luxrl_cc_test(
  NAME rl_actions_test
  SRCS actions_test.cc
  DEPS rl_actions lux_testing luxrl_status_matchers
)

# Per-step choices packed for the wire (lockstep replay).
luxrl_cc_library(
  NAME rl_choice_codec
  SRCS choice_codec.cc
  HDRS choice_codec.h
  DEPS rl_actions rl_spec lux_engine luxrl_check absl::status absl::strings
)

luxrl_cc_test(
  NAME rl_env_test
  SRCS reward_test.cc placement_test.cc batched_env_test.cc
       choice_codec_test.cc game_step_test.cc
  DEPS rl_batched_env rl_choice_codec lux_game_codec lux_testing
       luxrl_status_matchers
)

luxrl_cc_binary(
  NAME bench_rl
  SRCS bench_rl.cc
  DEPS rl_batched_env lux_conformance luxrl_progress absl::strings
)
