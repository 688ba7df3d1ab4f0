# Generated C++ for every .proto here, one library. Consumers include
# "proto/<name>.pb.h" (generated into <build>/proto/).
set(LUXRL_PROTO_OUT "${PROJECT_BINARY_DIR}/proto")
add_library(luxrl_proto STATIC league.proto config.proto)
target_link_libraries(luxrl_proto PUBLIC protobuf::libprotobuf)
target_include_directories(luxrl_proto PUBLIC "${PROJECT_BINARY_DIR}")
protobuf_generate(
  TARGET luxrl_proto
  LANGUAGE cpp
  IMPORT_DIRS "${CMAKE_CURRENT_SOURCE_DIR}"
  PROTOC_OUT_DIR "${LUXRL_PROTO_OUT}"
)
