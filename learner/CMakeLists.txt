luxrl_cc_library(
  NAME learner_ppo
  SRCS ppo.cc
  HDRS ppo.h
  DEPS nn_policy luxrl_config_proto luxrl_check absl::status absl::statusor
)

# Behaviour cloning from the scripted agents: recorded games, loss steps.
luxrl_cc_library(
  NAME learner_bc
  SRCS bc.cc
  HDRS bc.h
  DEPS nn_policy rl_actions rl_features rl_batched_env agents_policy
       agents_match agents_scripted lux_mapgen
       config_run config_text learner_checkpoint learner_trainer league_pool
       luxrl_metrics_log luxrl_clock
       luxrl_file_system luxrl_status torch absl::status absl::statusor
       absl::strings absl::str_format
)

# Learner ranks' collectives (c10d: TCPStore + ProcessGroupGloo).
luxrl_cc_library(
  NAME learner_collectives
  SRCS collectives.cc
  HDRS collectives.h
  DEPS config_rendezvous learner_ppo luxrl_clock luxrl_status torch gloo absl::status
       absl::statusor absl::strings
)

luxrl_cc_library(
  NAME learner_segment_batch
  SRCS segment_batch.cc
  HDRS segment_batch.h
  DEPS learner_ppo trajectory_segment luxrl_check absl::strings
)

luxrl_cc_library(
  NAME learner_checkpoint
  SRCS checkpoint.cc
  HDRS checkpoint.h
  DEPS learner_ppo luxrl_crc32 luxrl_file_system
       nlohmann_json::nlohmann_json absl::strings
)

# train_local's opponents: the in-process league pool.
luxrl_cc_library(
  NAME learner_pool_opponents
  SRCS pool_opponents.cc
  HDRS pool_opponents.h
  DEPS rollout_worker league_pool absl::strings
)

luxrl_cc_library(
  NAME learner_trainer
  SRCS trainer.cc
  HDRS trainer.h
  DEPS luxrl_clock learner_checkpoint learner_pool_opponents learner_ppo rollout_worker
       config_run config_text league_pool luxrl_metrics_log luxrl_seed
       luxrl_file_system absl::str_format
)

# The distributed learner (actors stream segments to it over ZeroMQ).
luxrl_cc_library(
  NAME learner_distributed
  SRCS distributed_learner.cc
  HDRS distributed_learner.h
  DEPS agents_match league_anchors learner_checkpoint learner_collectives learner_ppo
       learner_segment_batch learner_trainer rollout_worker trajectory_parameters trajectory_segment config_run
       config_text league_client luxrl_net luxrl_clock luxrl_metrics_log luxrl_seed
       luxrl_file_system absl::str_format absl::strings
)

luxrl_cc_binary(
  NAME learner
  SRCS learner_main.cc
  DEPS learner_distributed config_rendezvous config_run_args
)

# Update throughput with 1 and 2 data-parallel ranks (README "Performance").
luxrl_cc_binary(
  NAME bench_learner
  SRCS bench_learner.cc
  DEPS learner_collectives learner_ppo config_run config_run_args luxrl_clock
       absl::strings
)

luxrl_cc_binary(
  NAME train_local
  SRCS train_local_main.cc
  DEPS learner_trainer learner_bc config_run_args
)

# The mean of several checkpoints' weights as one checkpoint (README
# "Towards an agent that wins").
luxrl_cc_binary(
  NAME average_weights
  SRCS average_weights_main.cc
  DEPS learner_bc absl::strings
)

# Critic diagnostics: explained variance next to its ceiling (README
# "Training").
luxrl_cc_binary(
  NAME value_check
  SRCS value_check_main.cc
  DEPS learner_checkpoint learner_ppo rollout_worker config_run luxrl_seed
       absl::str_format absl::strings
)

luxrl_cc_test(
  NAME learner_test
  SRCS bc_test.cc checkpoint_test.cc collectives_test.cc distributed_learner_test.cc
       ppo_test.cc segment_batch_test.cc trainer_test.cc testing/on_ranks.h
  DEPS learner_bc learner_trainer learner_collectives learner_distributed learner_segment_batch
       rollout_segment_sink league_test_util luxrl_status_matchers
       luxrl_file_system_testing luxrl_event_file_reader_testing
  TIMEOUT 600
)

# value_check end to end on a tiny untrained net: the copies of a game stay
# one state up to the branch turn (it fails otherwise) and the table prints.
add_test(NAME value_check_smoke
         COMMAND value_check --set model.stage_channels=4
                 --set model.blocks_per_stage=1 --set model.head_hidden=8
                 --set model.critic_hidden=8 --set torch_threads=1
                 --maps 1 --branches 2 --turns 3,60)
set_tests_properties(value_check_smoke PROPERTIES
                     PASS_REGULAR_EXPRESSION "pooled +4 +8 " TIMEOUT 300)
