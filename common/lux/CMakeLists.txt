luxrl_cc_library(
  NAME lux_engine
  SRCS action.cc config.cc game.cc
  HDRS action.h config.h game.h state.h
  DEPS absl::status absl::statusor absl::strings luxrl_check
)

luxrl_cc_library(
  NAME lux_json
  SRCS action_json.cc obs_json.cc
  HDRS action_json.h obs_json.h
  DEPS lux_engine luxrl_status nlohmann_json::nlohmann_json
)

luxrl_cc_library(
  NAME lux_conformance
  SRCS trace.cc conformance.cc
  HDRS trace.h conformance.h
  DEPS lux_json ZLIB::ZLIB
)

luxrl_cc_binary(
  NAME lux_trace_check
  SRCS lux_trace_check.cc
  DEPS lux_conformance
)
