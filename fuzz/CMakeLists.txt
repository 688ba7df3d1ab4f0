# Fuzz targets (libFuzzer). With LUXRL_FUZZ=ON (clang; deploy/fuzz.sh) each
# is a libFuzzer binary; otherwise each is built with replay_main.cc and
# replays its committed inputs under corpus/<target>/ as a test
# (fuzz_regressions.<target>), so a crash once found stays fixed.

luxrl_cc_library(
  NAME fuzz_support
  SRCS fuzz_games.cc run_setup.cc
  HDRS fuzz_games.h run_setup.h
  DEPS agents_scripted config_run lux_engine lux_mapgen rl_batched_env
       rl_spec luxrl_check
)

function(luxrl_fuzz_target)
  cmake_parse_arguments(PARSE_ARGV 0 ARG "" "NAME" "SRCS;DEPS")
  _luxrl_record_deps(${ARG_NAME} ${ARG_DEPS})
  if(LUXRL_FUZZ)
    add_executable(${ARG_NAME} ${ARG_SRCS})
    target_link_options(${ARG_NAME} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${ARG_NAME} ${ARG_SRCS} replay_main.cc)
    add_test(NAME fuzz_regressions.${ARG_NAME}
             COMMAND ${ARG_NAME} "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${ARG_NAME}")
    set_tests_properties(fuzz_regressions.${ARG_NAME} PROPERTIES
                         LABELS unit TIMEOUT 120)
  endif()
  target_include_directories(${ARG_NAME} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS})
  target_compile_options(${ARG_NAME} PRIVATE ${LUXRL_WARNING_FLAGS})
endfunction()

luxrl_fuzz_target(
  NAME segment_fuzzer
  SRCS segment_fuzzer.cc
  DEPS fuzz_support trajectory_segment luxrl_trajectory_proto
)
luxrl_fuzz_target(
  NAME league_request_fuzzer
  SRCS league_request_fuzzer.cc
  DEPS league_server_lib league_pool luxrl_league_proto luxrl_check
)
luxrl_fuzz_target(
  NAME action_json_fuzzer
  SRCS action_json_fuzzer.cc
  DEPS fuzz_support lux_json nlohmann_json::nlohmann_json
)
luxrl_fuzz_target(
  NAME obs_json_fuzzer
  SRCS obs_json_fuzzer.cc
  DEPS fuzz_support lux_json nlohmann_json::nlohmann_json
)
luxrl_fuzz_target(
  NAME run_config_fuzzer
  SRCS run_config_fuzzer.cc
  DEPS config_run config_text luxrl_config_proto luxrl_check
)
luxrl_fuzz_target(
  NAME planes_fuzzer
  SRCS planes_fuzzer.cc
  DEPS fuzz_support rl_features
)
luxrl_fuzz_target(
  NAME game_codec_fuzzer
  SRCS game_codec_fuzzer.cc
  DEPS lux_engine lux_game_codec luxrl_check ZLIB::ZLIB
)

# Seed inputs from real data for deploy/fuzz.sh (links torch: a rollout).
if(NOT LUXRL_FUZZ)
  luxrl_cc_binary(
    NAME make_fuzz_seeds
    SRCS make_fuzz_seeds.cc
    DEPS fuzz_support config_run config_text lux_game_codec lux_json lux_testing
         rl_batched_env rl_features rollout_segment_sink rollout_worker
         league_protocol luxrl_league_proto absl::strings ZLIB::ZLIB
  )
endif()
