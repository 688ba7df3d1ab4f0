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
  SRCS league_opponents_test.cc evaluator_test.cc
  DEPS actor_evaluator actor_league_opponents league_server_lib
       league_test_util config_run luxrl_status_matchers
  TIMEOUT 300
)

# Evaluation games against scripted anchors, on a thread of an actor.
luxrl_cc_library(
  NAME actor_evaluator
  SRCS evaluator.cc
  HDRS evaluator.h
  DEPS agents_match agents_policy agents_scripted config_run nn_policy
       trajectory_segment luxrl_trajectory_proto luxrl_seed absl::statusor
       absl::strings
)

# The actor process: games, inference, segments to the learner.
luxrl_cc_library(
  NAME actor_lib
  SRCS actor.cc
  HDRS actor.h
  DEPS actor_evaluator actor_league_opponents league_anchors rollout_segment_sink
       rollout_worker
       trajectory_parameters trajectory_segment config_run league_client
       luxrl_net luxrl_clock luxrl_seed absl::str_format absl::strings
)

luxrl_cc_binary(
  NAME actor
  SRCS actor_main.cc
  DEPS actor_lib config_run_args absl::strings
)

# The actor's per-core throughput and where its time goes (inference, env,
# segment recording and serialization), without network or learner.
luxrl_cc_binary(
  NAME bench_actor
  SRCS bench_actor.cc
  DEPS rollout_segment_sink rollout_worker config_run config_run_args nn_policy
       luxrl_clock luxrl_seed absl::str_format absl::strings
)
