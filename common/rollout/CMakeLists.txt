# The rollout worker shared by train_local and (later) actor processes:
# acting policies, the opponent-source interface, and the worker that plays
# E games and hands every step to a sink.
luxrl_cc_library(
  NAME rollout_worker
  SRCS policy.cc rollout_worker.cc
  HDRS policy.h opponents.h rollout_worker.h
  DEPS luxrl_clock nn_policy rl_batched_env luxrl_check luxrl_status absl::status
       absl::statusor
)

# The actor's trajectory recorder (a StepSink that cuts segments).
luxrl_cc_library(
  NAME rollout_segment_sink
  SRCS segment_sink.cc
  HDRS segment_sink.h
  DEPS rollout_worker trajectory_segment luxrl_check
)

luxrl_cc_test(
  NAME rollout_test
  SRCS rollout_worker_test.cc
  DEPS rollout_worker lux_testing luxrl_status_matchers
  TIMEOUT 300
)
