luxrl_cc_library(
  NAME luxrl_net
  SRCS curve.cc zmq_util.cc
  HDRS curve.h zmq_util.h
  DEPS cppzmq absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME net_test
  SRCS curve_test.cc zmq_util_test.cc
  DEPS luxrl_net luxrl_status_matchers
)

luxrl_cc_binary(
  NAME luxrl_keys
  SRCS luxrl_keys.cc
  DEPS luxrl_net
)
