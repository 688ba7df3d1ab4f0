# TensorBoard event files and the metrics log (CSV + TensorBoard) of a run.

luxrl_cc_library(
  NAME luxrl_crc32c
  SRCS crc32c.cc
  HDRS crc32c.h
)

luxrl_cc_library(
  NAME luxrl_event_writer
  SRCS event_writer.cc
  HDRS event_writer.h
  DEPS luxrl_crc32c luxrl_file_system luxrl_status luxrl_tensorboard_proto
       absl::status absl::statusor absl::strings absl::str_format
)

luxrl_cc_library(
  NAME luxrl_metrics_log
  SRCS metrics_log.cc
  HDRS metrics_log.h
  DEPS luxrl_event_writer luxrl_csv_log luxrl_file_system luxrl_status
       absl::status absl::statusor absl::strings
)

luxrl_cc_test(
  NAME metrics_test
  SRCS event_writer_test.cc
  DEPS luxrl_metrics_log luxrl_event_writer luxrl_crc32c luxrl_event_file_reader_testing
       luxrl_file_system_testing luxrl_status_matchers
)

# Test support: an independent reader of event files.
luxrl_cc_library(
  NAME luxrl_event_file_reader_testing
  SRCS testing/event_file_reader.cc
  HDRS testing/event_file_reader.h
  DEPS GTest::gtest
)
