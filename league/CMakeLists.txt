luxrl_cc_library(
  NAME league_trueskill
  SRCS trueskill.cc
  HDRS trueskill.h
  DEPS absl::status absl::statusor absl::strings
)

luxrl_cc_library(
  NAME league_pfsp
  SRCS payoff.cc sampling.cc
  HDRS payoff.h sampling.h
  DEPS luxrl_strings league_trueskill
)

luxrl_cc_test(
  NAME league_trueskill_test
  SRCS trueskill_test.cc
  DEPS league_trueskill league_test_util luxrl_status_matchers
       nlohmann_json::nlohmann_json
  LABELS conformance
)

luxrl_cc_test(
  NAME league_pfsp_test
  SRCS anchors_test.cc payoff_test.cc sampling_test.cc
  DEPS league_anchors league_pfsp luxrl_status_matchers
)

# Scripted agents as anchor entries (player ids, fixed ratings).
luxrl_cc_library(
  NAME league_anchors
  SRCS anchors.cc
  HDRS anchors.h
  DEPS league_trueskill
)

# The plain record types (checkpoint info, entry, report) shared by pool,
# service and client.
luxrl_cc_library(
  NAME league_records
  SRCS records.cc
  HDRS records.h
  DEPS league_pfsp league_trueskill
)

luxrl_cc_library(
  NAME league_sha256
  SRCS sha256.cc
  HDRS sha256.h
)

# The league's stored config (pool limit, eviction, TrueSkill env, decay).
luxrl_cc_library(
  NAME league_config
  SRCS league_config.cc
  HDRS league_config.h
  DEPS league_pfsp league_trueskill absl::status absl::statusor absl::strings
)

# The protocol version and record <-> proto/league.proto conversions.
luxrl_cc_library(
  NAME league_protocol
  SRCS protocol.cc
  HDRS protocol.h
  DEPS league_records league_trueskill luxrl_league_proto absl::status
       absl::statusor absl::strings
)

# The league's settings from the run configuration (proto/config.proto).
luxrl_cc_library(
  NAME league_run_settings
  SRCS run_settings.cc
  HDRS run_settings.h
  DEPS league_config league_pfsp luxrl_config_proto absl::status
       absl::statusor absl::strings
)

# The durable pool (class League) and its on-disk formats (FORMAT.md).
luxrl_cc_library(
  NAME league_pool
  SRCS league.cc validation.cc index_format.cc journal_format.cc
  HDRS league.h validation.h index_format.h journal_format.h
  DEPS luxrl_strings league_config league_records league_sha256 league_pfsp
       league_trueskill luxrl_file_system luxrl_crc32 luxrl_check luxrl_status
       nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME league_pool_test
  SRCS league_test.cc journal_format_test.cc run_settings_test.cc
  DEPS league_pool league_run_settings league_test_util luxrl_status_matchers
       ZLIB::ZLIB
)

# What actors, the learner and league_ctl link to talk to a league_server:
# no pool, no service, no server.
luxrl_cc_library(
  NAME league_client
  SRCS client.cc
  HDRS client.h
  DEPS league_records league_protocol league_sha256 league_trueskill
       luxrl_net luxrl_league_proto luxrl_status absl::status absl::statusor
       absl::strings
)

# The request handler over one League and its ZeroMQ ROUTER server.
luxrl_cc_library(
  NAME league_server_lib
  SRCS service.cc server.cc
  HDRS service.h server.h
  DEPS luxrl_clock league_pool league_protocol league_pfsp luxrl_net
       luxrl_league_proto
       luxrl_check luxrl_status absl::status absl::statusor absl::strings
       absl::time
)

luxrl_cc_library(
  NAME league_ctl_lib
  SRCS ctl.cc
  HDRS ctl.h
  DEPS league_client league_pfsp league_trueskill luxrl_file_system
       absl::flags absl::strings
)

# league_client must not need the pool: a client-only binary that fails to
# link if client.cc comes to use it.
luxrl_cc_test(
  NAME league_client_test
  SRCS client_test.cc
  DEPS league_client luxrl_status_matchers
)

# Test-only helpers for league's tests: temp folders, a forwarding file
# system, the TrueSkill reference vectors and a server on a thread.
luxrl_cc_library(
  NAME league_test_util
  SRCS testing/league_test_util.cc
  HDRS testing/league_test_util.h
  DEPS league_server_lib league_trueskill league_pool luxrl_file_system
       luxrl_file_system_testing
       luxrl_shared_data_testing luxrl_status_matchers
       nlohmann_json::nlohmann_json GTest::gtest absl::status absl::statusor
       absl::strings
)

luxrl_cc_binary(
  NAME league_server
  SRCS server_main.cc
  DEPS league_server_lib league_run_settings config_text luxrl_config_proto
       luxrl_file_system
       absl::flags absl::flags_parse absl::flags_usage
)

luxrl_cc_binary(
  NAME league_ctl
  SRCS ctl_main.cc
  DEPS league_ctl_lib
)

luxrl_cc_binary(
  NAME bench_league
  SRCS bench_league.cc
  DEPS league_server_lib league_client luxrl_progress absl::flags
       absl::flags_parse absl::strings
)

luxrl_cc_test(
  NAME league_server_test
  SRCS service_test.cc server_test.cc ctl_test.cc
  DEPS league_ctl_lib league_client league_server_lib league_test_util
       luxrl_status_matchers
  TIMEOUT 300
)

# league_client must not depend on the pool or the server (actors and the
# learner link it): checked over its link dependencies at configure time.
function(luxrl_league_check_no_dep target forbidden)
  set(pending ${target})
  set(seen "")
  while(pending)
    list(POP_FRONT pending current)
    if(current IN_LIST seen OR NOT TARGET ${current})
      continue()
    endif()
    list(APPEND seen ${current})
    get_target_property(deps ${current} INTERFACE_LINK_LIBRARIES)
    if(NOT deps)
      continue()
    endif()
    foreach(dep IN LISTS deps)
      if(dep IN_LIST forbidden)
        message(FATAL_ERROR "${target} depends on ${dep} (through ${current})")
      endif()
      list(APPEND pending ${dep})
    endforeach()
  endwhile()
endfunction()
luxrl_league_check_no_dep(league_client
                          "league_pool;league_server_lib;league_config")
luxrl_league_check_no_dep(league_ctl_lib "league_pool;league_server_lib")
