luxrl_cc_library(
  NAME lux_engine
  SRCS action.cc config.cc game.cc
  HDRS action.h config.h game.h state.h
  DEPS absl::status absl::statusor absl::strings luxrl_check
)

# Binary game snapshots for lockstep replay.
luxrl_cc_library(
  NAME lux_game_codec
  SRCS game_codec.cc
  HDRS game_codec.h
  DEPS lux_engine luxrl_fnv absl::status absl::statusor
       absl::strings ZLIB::ZLIB
)

luxrl_cc_library(
  NAME lux_json
  SRCS action_json.cc json_fields.cc obs_json.cc
  HDRS action_json.h json_fields.h obs_json.h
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
  DEPS lux_conformance luxrl_progress
)

# Random boards, random (valid and malformed) actions and random games, for property tests and
# benchmarks; StateBuilder, hand-built main-phase states for focused tests.
luxrl_cc_library(
  NAME lux_testing
  SRCS testing/random_game.cc testing/state_builder.cc
  HDRS testing/random_game.h testing/state_builder.h
  DEPS lux_json
)

luxrl_cc_test(
  NAME lux_rules_test
  SRCS game_rules_test.cc game_codec_test.cc
  DEPS lux_json lux_game_codec lux_testing luxrl_status_matchers
)

# Gzip files cut where a test wants and files in a folder per test, for the
# readers of traces and map corpora.
luxrl_cc_library(
  NAME lux_gzip_testing
  SRCS testing/gzip_files.cc
  HDRS testing/gzip_files.h
  DEPS luxrl_check ZLIB::ZLIB GTest::gtest absl::strings
)

luxrl_cc_test(
  NAME lux_json_test
  SRCS config_test.cc action_json_test.cc obs_json_test.cc trace_test.cc
       map_corpus_test.cc replay_test.cc render_test.cc
  DEPS lux_conformance lux_map_corpus lux_mapgen lux_gzip_testing lux_render
       lux_testing luxrl_shared_data_testing luxrl_status_matchers
)

luxrl_cc_test(
  NAME lux_property_test
  SRCS game_property_test.cc
  DEPS lux_testing luxrl_status_matchers
  LABELS property
  TIMEOUT 600
)

luxrl_cc_test(
  NAME lux_conformance_test
  SRCS conformance_test.cc
  DEPS lux_conformance luxrl_status_matchers luxrl_shared_data_testing
  LABELS conformance
  TIMEOUT 900
)

luxrl_cc_binary(
  NAME bench_engine
  SRCS bench_engine.cc
  DEPS lux_conformance luxrl_progress
)

luxrl_cc_library(
  NAME lux_mapgen
  SRCS mapgen.cc numpy_random.cc simplex_noise.cc
  HDRS mapgen.h numpy_random.h simplex_noise.h
  DEPS lux_engine
)

# The recorded map corpus: records read with their types checked, and the
# difference of a generated map from one.
luxrl_cc_library(
  NAME lux_map_corpus
  SRCS map_corpus.cc
  HDRS map_corpus.h
  DEPS lux_mapgen lux_conformance luxrl_status nlohmann_json::nlohmann_json
       absl::status absl::statusor absl::strings
)

# Pictures of boards and game frames (lux_map --png, lux_match --png).
luxrl_cc_library(
  NAME lux_render
  SRCS render.cc
  HDRS render.h
  DEPS lux_engine luxrl_png luxrl_check absl::status absl::strings
)

luxrl_cc_binary(
  NAME lux_map
  SRCS lux_map.cc
  DEPS lux_mapgen lux_map_corpus lux_render luxrl_progress
)

luxrl_cc_binary(
  NAME bench_mapgen
  SRCS bench_mapgen.cc
  DEPS lux_mapgen luxrl_progress
)

luxrl_cc_test(
  NAME lux_mapgen_test
  SRCS mapgen_test.cc
  DEPS lux_mapgen lux_map_corpus luxrl_status_matchers
       luxrl_shared_data_testing
  LABELS conformance
)
