luxrl_cc_library(
  NAME nn_shape
  SRCS model_shape.cc
  HDRS model_shape.h
  DEPS luxrl_config_proto rl_spec absl::status absl::statusor absl::strings
)

luxrl_cc_library(
  NAME nn_policy
  SRCS policy_net.cc distributions.cc
  HDRS policy_net.h distributions.h
  DEPS nn_shape rl_spec luxrl_check luxrl_crc32 torch absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME nn_test
  SRCS nn_test.cc
  DEPS nn_policy rl_spec luxrl_status_matchers
  TIMEOUT 300
)

luxrl_cc_binary(
  NAME bench_nn
  SRCS bench_nn.cc
  DEPS nn_policy luxrl_progress absl::strings
)
