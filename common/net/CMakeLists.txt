luxrl_cc_library(
  NAME luxrl_net
  SRCS zmq_util.cc
  HDRS zmq_util.h
  DEPS cppzmq absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME net_test
  SRCS zmq_util_test.cc
  DEPS luxrl_net luxrl_status_matchers
)
