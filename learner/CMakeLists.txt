luxrl_cc_library(
  NAME proto_config
  SRCS proto_config.cc
  HDRS proto_config.h
  DEPS protobuf::libprotobuf luxrl_status absl::status absl::statusor
       absl::strings
)

luxrl_cc_library(
  NAME learner_config
  SRCS run_config.cc
  HDRS run_config.h
  DEPS proto_config luxrl_proto nn_shape rl_batched_env league_pool
)

luxrl_cc_library(
  NAME learner_ppo
  SRCS ppo.cc
  HDRS ppo.h
  DEPS nn_policy luxrl_proto
)

luxrl_cc_library(
  NAME learner_trainer
  SRCS trainer.cc checkpoint.cc
  HDRS trainer.h checkpoint.h
  DEPS learner_ppo learner_config league_pool rl_batched_env
       nlohmann_json::nlohmann_json absl::str_format
)

luxrl_cc_binary(
  NAME train_local
  SRCS train_local_main.cc
  DEPS learner_trainer
)

luxrl_cc_test(
  NAME learner_config_test
  SRCS run_config_test.cc
  DEPS learner_config luxrl_status_matchers
)

luxrl_cc_test(
  NAME learner_test
  SRCS ppo_test.cc trainer_test.cc
  DEPS learner_trainer luxrl_status_matchers
  TIMEOUT 600
)
