# Trajectory segments for lockstep replay (actors <-> learner; torch-free).
luxrl_cc_library(
  NAME trajectory_segment
  SRCS segment.cc
  HDRS segment.h
  DEPS rl_batched_env rl_choice_codec lux_game_codec luxrl_trajectory_proto
       luxrl_check luxrl_strings absl::status absl::statusor absl::strings
)

luxrl_cc_library(
  NAME trajectory_parameters
  SRCS parameters.cc
  HDRS parameters.h
  DEPS trajectory_segment luxrl_trajectory_proto luxrl_check absl::statusor
       absl::strings
)

luxrl_cc_test(
  NAME trajectory_test
  SRCS parameters_test.cc segment_test.cc
  DEPS trajectory_parameters trajectory_segment rl_batched_env
       luxrl_status_matchers
)
