luxrl_cc_library(
  NAME luxrl_check
  HDRS check.h
)

luxrl_cc_library(
  NAME luxrl_status
  HDRS status_macros.h
  DEPS absl::status absl::statusor
)

luxrl_cc_library(
  NAME luxrl_status_matchers
  HDRS status_matchers.h
  DEPS luxrl_status GTest::gmock
)

luxrl_cc_test(
  NAME util_test
  SRCS status_test.cc png_writer_test.cc progress_test.cc
       testing/shared_data_test.cc
  DEPS luxrl_status luxrl_status_matchers luxrl_png luxrl_progress
       luxrl_shared_data_testing
)

luxrl_cc_library(
  NAME luxrl_png
  SRCS png_writer.cc
  HDRS png_writer.h
  DEPS luxrl_crc32 absl::status absl::strings ZLIB::ZLIB
)

luxrl_cc_library(
  NAME luxrl_crc32
  SRCS crc32.cc
  HDRS crc32.h
  DEPS ZLIB::ZLIB
)

# The file system interface (leveldb-style Env) and its POSIX implementation.
luxrl_cc_library(
  NAME luxrl_file_system
  SRCS file_system.cc
  HDRS file_system.h
  DEPS luxrl_strings luxrl_status absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME util_io_test
  SRCS crc32_test.cc file_system_test.cc
  DEPS luxrl_crc32 luxrl_file_system luxrl_status_matchers
)

# Test support: the shared data folder ($LUXRL_SHARED_DIR, else the configured
# default) and LUXRL_SKIP_OR_FAIL_IF*, which skip a test when the data is
# absent, or fail it when LUXRL_REQUIRE_SHARED=1.
luxrl_cc_library(
  NAME luxrl_shared_data_testing
  SRCS testing/shared_data.cc
  HDRS testing/shared_data.h
  DEPS GTest::gtest
)
target_compile_definitions(luxrl_shared_data_testing PRIVATE
                           "LUXRL_SHARED_DIR_DEFAULT=\"${LUXRL_SHARED_DIR}\"")

# Test support: a forwarding and a crash-simulating file system.
luxrl_cc_library(
  NAME luxrl_file_system_testing
  SRCS testing/file_systems.cc
  HDRS testing/file_systems.h
  DEPS luxrl_file_system luxrl_status luxrl_strings absl::status absl::statusor
       absl::strings
)

luxrl_cc_library(
  NAME luxrl_csv_log
  SRCS csv_log.cc
  HDRS csv_log.h
  DEPS absl::status absl::statusor absl::strings absl::str_format
)

luxrl_cc_library(
  NAME luxrl_seed
  HDRS seed.h
)

luxrl_cc_library(
  NAME luxrl_fnv
  HDRS fnv.h
)

luxrl_cc_library(
  NAME luxrl_strings
  HDRS strings.h
  DEPS absl::strings
)

luxrl_cc_library(
  NAME luxrl_clock
  HDRS clock.h
)

# Progress bars (a terminal) and progress lines (logs) on stderr for the
# long tools.
luxrl_cc_library(
  NAME luxrl_progress
  SRCS progress.cc
  HDRS progress.h
  DEPS luxrl_clock absl::strings absl::str_format
)
