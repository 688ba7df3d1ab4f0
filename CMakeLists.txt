cmake_minimum_required(VERSION 3.25)

project(luxrl CXX)

# ---------------------------------------------------------------------------
# Language and build settings.
# ---------------------------------------------------------------------------
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

get_property(_luxrl_multi_config GLOBAL PROPERTY GENERATOR_IS_MULTI_CONFIG)
if(NOT _luxrl_multi_config AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING
      "Build type (Debug, Release, RelWithDebInfo, MinSizeRel)" FORCE)
endif()

find_program(LUXRL_CCACHE_PROGRAM ccache)
if(LUXRL_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${LUXRL_CCACHE_PROGRAM}")
endif()

# ---------------------------------------------------------------------------
# Options.
# ---------------------------------------------------------------------------
option(LUXRL_SANITIZE
       "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(LUXRL_SANITIZE)
  set(_luxrl_sanitize_flags
      -fsanitize=address,undefined -fno-omit-frame-pointer
      -fno-sanitize-recover=undefined)
  # -O1 -g comes after the build type's flags on the command line, so it wins.
  add_compile_options(${_luxrl_sanitize_flags} -O1 -g)
  add_link_options(${_luxrl_sanitize_flags})
endif()

option(LUXRL_FUZZ
       "Build the fuzz targets (fuzz/) as libFuzzer binaries (clang; deploy/fuzz.sh)"
       OFF)
if(LUXRL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "LUXRL_FUZZ needs clang (CXX=clang++)")
  endif()
  # Coverage instrumentation for everything; the fuzz targets link the
  # libFuzzer driver (fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Folder with the conformance data (traces, map corpus, reference vectors).
# It may be absent: conformance tests then skip with a message.
set(LUXRL_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "Folder with shared conformance data (may be absent)")
# REALPATH does not require the path to exist. This shadows the cache entry
# with its normalised absolute form for the rest of the configure step.
get_filename_component(LUXRL_SHARED_DIR "${LUXRL_SHARED_DIR}" REALPATH
                       BASE_DIR "${CMAKE_SOURCE_DIR}")
if(NOT IS_DIRECTORY "${LUXRL_SHARED_DIR}")
  message(STATUS "luxrl: shared folder ${LUXRL_SHARED_DIR} not found; "
                 "conformance tests will skip")
endif()

include(cmake/LuxrlHelpers.cmake)

# ---------------------------------------------------------------------------
# Dependencies.
# ---------------------------------------------------------------------------
find_package(absl REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
find_package(GTest REQUIRED)
find_package(Protobuf REQUIRED)
find_package(cppzmq REQUIRED)
# LibTorch: Debian's libtorch-dev (CPU), or an external one given with
# -DCMAKE_PREFIX_PATH / -DTorch_DIR (e.g. a pip-installed CUDA PyTorch:
# python3 -c 'import torch; print(torch.utils.cmake_prefix_path)'; see
# deploy/gpu_check.sh). Only common/nn and learner/ link it.
find_package(Torch REQUIRED)
message(STATUS "LibTorch ${Torch_VERSION} from ${Torch_DIR}")
# Gloo: the headers of c10d's ProcessGroupGloo. Its code is inside
# libtorch_cpu (Debian's and PyTorch's); Debian's headers come with
# libgloo-dev (no CMake package), PyTorch's are among its own headers.
find_path(LUXRL_GLOO_INCLUDE_DIR gloo/config.h HINTS ${TORCH_INCLUDE_DIRS}
          REQUIRED)
find_library(LUXRL_GLOO_LIBRARY gloo)
if(LUXRL_GLOO_LIBRARY)
  add_library(gloo UNKNOWN IMPORTED)
  set_target_properties(gloo PROPERTIES
    IMPORTED_LOCATION "${LUXRL_GLOO_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${LUXRL_GLOO_INCLUDE_DIR}")
else()
  add_library(gloo INTERFACE IMPORTED)
  set_target_properties(gloo PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${LUXRL_GLOO_INCLUDE_DIR}")
endif()

enable_testing()

# ---------------------------------------------------------------------------
# Modules.
# ---------------------------------------------------------------------------
add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(league)
add_subdirectory(learner)
add_subdirectory(actor)
add_subdirectory(tests)
add_subdirectory(fuzz)

luxrl_check_dependencies()
