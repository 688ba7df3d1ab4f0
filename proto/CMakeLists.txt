# Generated C++ for the .proto files, one library per schema so that a module
# links only what it reads: luxrl_config_proto (config.proto, the run
# configuration: every process), luxrl_league_proto (league.proto, the league
# protocol: the league's service, client and tools), luxrl_trajectory_proto
# (trajectory.proto: segments and parameters, actors <-> learner) and
# luxrl_tensorboard_proto (tensorboard.proto: TensorBoard's Event and Summary,
# for common/metrics). Consumers
# include "proto/<name>.pb.h" (generated into <build>/proto/).
set(LUXRL_PROTO_OUT "${PROJECT_BINARY_DIR}/proto")

function(luxrl_proto_library name proto)
  add_library(${name} STATIC ${proto})
  target_link_libraries(${name} PUBLIC protobuf::libprotobuf)
  target_include_directories(${name} PUBLIC "${PROJECT_BINARY_DIR}")
  protobuf_generate(
    TARGET ${name}
    LANGUAGE cpp
    IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
    PROTOC_OUT_DIR "${LUXRL_PROTO_OUT}"
  )
  add_library(luxrl::${name} ALIAS ${name})
endfunction()

luxrl_proto_library(luxrl_config_proto config.proto)
luxrl_proto_library(luxrl_league_proto league.proto)
luxrl_proto_library(luxrl_trajectory_proto trajectory.proto)
luxrl_proto_library(luxrl_tensorboard_proto tensorboard.proto)
