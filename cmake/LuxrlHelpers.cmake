# Helper functions for declaring luxrl targets in a uniform way.
#
#   luxrl_cc_library(NAME <name> [SRCS <src>...] [HDRS <hdr>...] [DEPS <dep>...]
#                    [PUBLIC_DEFINES <def>...])
#     STATIC library, or INTERFACE library when SRCS is empty. Consumers get
#     the repository root as include directory, so headers are included by
#     their full path: #include "common/util/status_macros.h". DEPS are linked
#     PUBLIC (INTERFACE for header-only libraries).
#
#   luxrl_cc_binary(NAME <name> SRCS <src>... [DEPS <dep>...])
#     Executable linked with DEPS.
#
#   luxrl_cc_test(NAME <name> SRCS <src>... [DEPS <dep>...] [LABELS <label>...]
#                 [TIMEOUT <seconds>])
#     GoogleTest executable linked with GTest::gmock and GTest::gtest_main;
#     every test case becomes a ctest test named <name>.<Suite>.<Case>, with
#     the given LABELS (default: unit) and TIMEOUT (default: 120 s). The
#     compile definition LUXRL_SHARED_DIR_DEFAULT holds the configured shared
#     data folder as a string literal.
#
#   luxrl_check_dependencies()
#     Called once after every module is added: fails the configure step when
#     a DEPS entry of any luxrl target is not a target (a misspelt name would
#     otherwise become a "-l<name>" linker flag and fail late, or not at all
#     for a header-only library). Every library also gets an alias
#     luxrl::<name>.
#
# Our own targets compile with -Wall -Wextra; the flags are set per target so
# third-party code is not affected.

include_guard(GLOBAL)
include(GoogleTest)

set(LUXRL_WARNING_FLAGS -Wall -Wextra)

# Remembers "<target>|<dep>" for luxrl_check_dependencies.
function(_luxrl_record_deps target)
  foreach(dep IN LISTS ARGN)
    set_property(GLOBAL APPEND PROPERTY LUXRL_DECLARED_DEPS "${target}|${dep}")
  endforeach()
endfunction()

function(luxrl_check_dependencies)
  get_property(pairs GLOBAL PROPERTY LUXRL_DECLARED_DEPS)
  set(missing "")
  foreach(pair IN LISTS pairs)
    string(REPLACE "|" ";" parts "${pair}")
    list(GET parts 0 target)
    list(GET parts 1 dep)
    if(NOT TARGET "${dep}")
      string(APPEND missing "\n  ${target} depends on \"${dep}\", which is no target")
    endif()
  endforeach()
  if(missing)
    message(FATAL_ERROR "luxrl: unknown dependencies (misspelt?):${missing}")
  endif()
endfunction()

function(luxrl_cc_library)
  cmake_parse_arguments(PARSE_ARGV 0 ARG "" "NAME" "SRCS;HDRS;DEPS;PUBLIC_DEFINES")
  if(NOT ARG_NAME)
    message(FATAL_ERROR "luxrl_cc_library: NAME is required")
  endif()
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR
            "luxrl_cc_library(${ARG_NAME}): unknown arguments: ${ARG_UNPARSED_ARGUMENTS}")
  endif()

  _luxrl_record_deps(${ARG_NAME} ${ARG_DEPS})
  if(ARG_SRCS)
    add_library(${ARG_NAME} STATIC ${ARG_SRCS} ${ARG_HDRS})
    target_include_directories(${ARG_NAME} PUBLIC "${PROJECT_SOURCE_DIR}")
    target_link_libraries(${ARG_NAME} PUBLIC ${ARG_DEPS})
    target_compile_definitions(${ARG_NAME} PUBLIC ${ARG_PUBLIC_DEFINES})
    target_compile_options(${ARG_NAME} PRIVATE ${LUXRL_WARNING_FLAGS})
  else()
    # Headers listed here are for IDEs only; they are not propagated.
    add_library(${ARG_NAME} INTERFACE ${ARG_HDRS})
    target_include_directories(${ARG_NAME} INTERFACE "${PROJECT_SOURCE_DIR}")
    target_link_libraries(${ARG_NAME} INTERFACE ${ARG_DEPS})
    target_compile_definitions(${ARG_NAME} INTERFACE ${ARG_PUBLIC_DEFINES})
  endif()
  add_library(luxrl::${ARG_NAME} ALIAS ${ARG_NAME})
endfunction()

function(luxrl_cc_binary)
  cmake_parse_arguments(PARSE_ARGV 0 ARG "" "NAME" "SRCS;DEPS")
  if(NOT ARG_NAME OR NOT ARG_SRCS)
    message(FATAL_ERROR "luxrl_cc_binary: NAME and SRCS are required")
  endif()
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR
            "luxrl_cc_binary(${ARG_NAME}): unknown arguments: ${ARG_UNPARSED_ARGUMENTS}")
  endif()

  _luxrl_record_deps(${ARG_NAME} ${ARG_DEPS})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS})
  target_compile_options(${ARG_NAME} PRIVATE ${LUXRL_WARNING_FLAGS})
endfunction()

function(luxrl_cc_test)
  cmake_parse_arguments(PARSE_ARGV 0 ARG "" "NAME;TIMEOUT" "SRCS;DEPS;LABELS")
  if(NOT ARG_NAME OR NOT ARG_SRCS)
    message(FATAL_ERROR "luxrl_cc_test: NAME and SRCS are required")
  endif()
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR
            "luxrl_cc_test(${ARG_NAME}): unknown arguments: ${ARG_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()

  _luxrl_record_deps(${ARG_NAME} ${ARG_DEPS})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${ARG_NAME} PRIVATE
                             "LUXRL_SHARED_DIR_DEFAULT=\"${LUXRL_SHARED_DIR}\"")
  target_compile_options(${ARG_NAME} PRIVATE ${LUXRL_WARNING_FLAGS})

  # Every test case becomes a ctest test "<name>.<Suite>.<Case>", listed by
  # running the built binary (--gtest_list_tests).
  list(LENGTH ARG_LABELS _luxrl_label_count)
  if(_luxrl_label_count EQUAL 1)
    gtest_discover_tests(${ARG_NAME}
      TEST_PREFIX "${ARG_NAME}."
      DISCOVERY_TIMEOUT 60
      PROPERTIES LABELS ${ARG_LABELS} TIMEOUT ${ARG_TIMEOUT})
  else()
    # gtest_discover_tests flattens list-valued PROPERTIES, so several labels
    # are applied by a script that ctest runs after the discovered tests.
    gtest_discover_tests(${ARG_NAME}
      TEST_PREFIX "${ARG_NAME}."
      TEST_LIST ${ARG_NAME}_TESTS
      DISCOVERY_TIMEOUT 60
      PROPERTIES TIMEOUT ${ARG_TIMEOUT})
    set(_luxrl_labels_script "${CMAKE_CURRENT_BINARY_DIR}/${ARG_NAME}_labels.cmake")
    file(WRITE "${_luxrl_labels_script}"
         "if(${ARG_NAME}_TESTS)\n"
         "  set_tests_properties(\${${ARG_NAME}_TESTS} PROPERTIES LABELS \"${ARG_LABELS}\")\n"
         "endif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${_luxrl_labels_script}")
  endif()
endfunction()
