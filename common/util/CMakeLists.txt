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
  SRCS status_test.cc png_writer_test.cc
  DEPS luxrl_status luxrl_status_matchers luxrl_png
)

luxrl_cc_library(
  NAME luxrl_png
  SRCS png_writer.cc
  HDRS png_writer.h
  DEPS absl::status absl::strings ZLIB::ZLIB
)
