# Tests of the built tools and deploy scripts run as processes, as a user
# runs them. Every child runs in its own process group and is killed with it
# at the end of its test (tests/testing/subprocess.h).

luxrl_cc_library(
  NAME luxrl_subprocess_testing
  SRCS testing/subprocess.cc
  HDRS testing/subprocess.h
  DEPS GTest::gtest
)

luxrl_cc_test(
  NAME process_test
  SRCS lux_tools_test.cc league_server_process_test.cc league_script_test.cc
  DEPS luxrl_subprocess_testing lux_conformance lux_gzip_testing
       luxrl_shared_data_testing luxrl_status_matchers
       luxrl_event_file_reader_testing absl::strings
  LABELS process
  TIMEOUT 300
)
target_compile_definitions(process_test PRIVATE
  "LUXRL_REPO_DIR=\"${PROJECT_SOURCE_DIR}\""
  "LUXRL_BUILD_DIR=\"${PROJECT_BINARY_DIR}\""
  "LUX_MAP_BIN=\"$<TARGET_FILE:lux_map>\""
  "LUX_TRACE_CHECK_BIN=\"$<TARGET_FILE:lux_trace_check>\""
  "LUX_MATCH_BIN=\"$<TARGET_FILE:lux_match>\""
  "LUX_AGENT_BIN=\"$<TARGET_FILE:lux_agent>\""
  "TRAIN_LOCAL_BIN=\"$<TARGET_FILE:train_local>\""
  "LEAGUE_SERVER_BIN=\"$<TARGET_FILE:league_server>\""
  "LEAGUE_CTL_BIN=\"$<TARGET_FILE:league_ctl>\""
  "AVERAGE_WEIGHTS_BIN=\"$<TARGET_FILE:average_weights>\"")
# The programs under test are built with it.
add_dependencies(process_test lux_map lux_trace_check lux_match lux_agent
                 train_local league_server league_ctl average_weights)

# A distributed run (league_server, learner, actors) as processes on
# loopback, and deploy/launch.sh starting one.
luxrl_cc_test(
  NAME distributed_test
  SRCS distributed_test.cc
  DEPS luxrl_subprocess_testing lux_gzip_testing luxrl_event_file_reader_testing
       cppzmq absl::strings
       absl::str_format
  LABELS process
  TIMEOUT 600
)
target_compile_definitions(distributed_test PRIVATE
  "LUXRL_REPO_DIR=\"${PROJECT_SOURCE_DIR}\""
  "LUXRL_BUILD_DIR=\"${PROJECT_BINARY_DIR}\""
  "LEAGUE_SERVER_BIN=\"$<TARGET_FILE:league_server>\""
  "LEARNER_BIN=\"$<TARGET_FILE:learner>\""
  "ACTOR_BIN=\"$<TARGET_FILE:actor>\""
  "LEAGUE_CTL_BIN=\"$<TARGET_FILE:league_ctl>\"")
# The programs under test are built with it.
add_dependencies(distributed_test league_server learner actor league_ctl
                 luxrl_plot)

# What the launchers across machines share in their tests: shared-
# infrastructure checks, free ports, tools under a time limit, the learner's
# files, killing a run's leftovers.
luxrl_cc_library(
  NAME luxrl_launch_testing
  SRCS testing/launch_testing.cc
  HDRS testing/launch_testing.h
  DEPS luxrl_subprocess_testing GTest::gtest absl::strings
)

# deploy/launch.sh hosts over an sshd of the test's own (127.0.0.1 and
# 127.0.0.2 as two hosts), its hosts file checks, and launch.sh local with two
# learner ranks.
luxrl_cc_test(
  NAME ssh_launch_test
  SRCS ssh_launch_test.cc
  DEPS luxrl_launch_testing luxrl_subprocess_testing lux_gzip_testing
       absl::strings
  LABELS process
  TIMEOUT 300
)
target_compile_definitions(ssh_launch_test PRIVATE
  "LUXRL_REPO_DIR=\"${PROJECT_SOURCE_DIR}\""
  "LUXRL_BUILD_DIR=\"${PROJECT_BINARY_DIR}\"")
# The programs under test are built with it.
add_dependencies(ssh_launch_test league_server learner actor league_ctl)

# deploy/slurm/luxrl.sbatch as a heterogeneous job on a Slurm cluster of the
# test's own (munged, slurmctld and two slurmd on this machine).
luxrl_cc_test(
  NAME slurm_test
  SRCS slurm_test.cc
  DEPS luxrl_launch_testing luxrl_subprocess_testing lux_gzip_testing
       absl::strings
  LABELS process
  TIMEOUT 300
)
target_compile_definitions(slurm_test PRIVATE
  "LUXRL_REPO_DIR=\"${PROJECT_SOURCE_DIR}\""
  "LUXRL_BUILD_DIR=\"${PROJECT_BINARY_DIR}\"")
add_dependencies(slurm_test league_server learner actor)
add_subdirectory(chaos)
