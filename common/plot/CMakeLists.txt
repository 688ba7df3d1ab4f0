# luxrl_plot: the training curves of a run's metrics.csv as a PNG (issue 16).
# Torch-free: a bitmap font, an RGB canvas and the chart layout.
luxrl_cc_library(
  NAME luxrl_plot_canvas
  SRCS font.cc canvas.cc
  HDRS font.h canvas.h
  DEPS luxrl_png absl::status
)

luxrl_cc_library(
  NAME luxrl_plot_curves
  SRCS curves.cc
  HDRS curves.h
  DEPS luxrl_plot_canvas luxrl_file_system absl::status absl::statusor
       absl::strings absl::str_format
)

luxrl_cc_binary(
  NAME luxrl_plot
  SRCS luxrl_plot_main.cc
  DEPS luxrl_plot_curves luxrl_file_system absl::strings
)

luxrl_cc_test(
  NAME plot_test
  SRCS plot_test.cc
  DEPS luxrl_plot_curves luxrl_file_system luxrl_status_matchers ZLIB::ZLIB
)
# The test runs the binary.
add_dependencies(plot_test luxrl_plot)
target_compile_definitions(plot_test PRIVATE
                           "LUXRL_PLOT_BIN=\"$<TARGET_FILE:luxrl_plot>\"")
