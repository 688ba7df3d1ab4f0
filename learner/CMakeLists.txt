luxrl_cc_library(
  NAME learner_ppo
  SRCS ppo.cc
  HDRS ppo.h
  DEPS nn_policy luxrl_config_proto luxrl_check absl::status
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
       config_run config_text league_pool luxrl_csv_log luxrl_seed
       luxrl_file_system absl::str_format
)

luxrl_cc_binary(
  NAME train_local
  SRCS train_local_main.cc
  DEPS learner_trainer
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
  SRCS checkpoint_test.cc ppo_test.cc trainer_test.cc
  DEPS learner_trainer luxrl_status_matchers luxrl_file_system_testing
  TIMEOUT 600
)
