# The run configuration shared by every process: text-format loading and
# --set overrides (text_config), and the RunConfig's validation and adapters
# to the settings of rl, nn and league (run_config). Torch-free.
luxrl_cc_library(
  NAME config_text
  SRCS text_config.cc
  HDRS text_config.h
  DEPS luxrl_strings protobuf::libprotobuf luxrl_status absl::status absl::statusor
       absl::strings
)

luxrl_cc_library(
  NAME config_run
  SRCS run_config.cc
  HDRS run_config.h
  DEPS agents_scripted config_text luxrl_config_proto nn_shape rl_batched_env
       league_config league_pfsp league_run_settings luxrl_fnv luxrl_status
)

luxrl_cc_library(
  NAME config_run_args
  SRCS run_args.cc
  HDRS run_args.h
  DEPS absl::strings
)

# Learner ranks' rendezvous from torchrun's or Slurm's environment.
luxrl_cc_library(
  NAME config_rendezvous
  SRCS rendezvous.cc
  HDRS rendezvous.h
  DEPS luxrl_strings absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME config_test
  SRCS rendezvous_test.cc run_config_test.cc
  DEPS config_rendezvous config_run luxrl_status_matchers
)
