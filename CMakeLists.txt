cmake_minimum_required(VERSION 3.22)
project(ugs_loc LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(UGS_NATIVE "Compile for this machine's CPU (-march=native)" ON)
option(UGS_BUILD_TESTS "Build the tests" ON)
option(UGS_BUILD_TOOLS "Build the tools/ bench commands" ON)

# No FMA contraction anywhere: the SIMD renderer and its scalar reference
# (in the tests) must round identically.
# -Wno-maybe-uninitialized: GCC 12 false positives inside its AVX-512 headers
# when Eigen is built with -march=native.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-maybe-uninitialized -ffp-contract=off)
if(UGS_NATIVE)
  add_compile_options(-march=native)
endif()

# Debian's OpenVDB ships only a Find module, in its own cmake/OpenVDB folder.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB ${CMAKE_SOURCE_DIR}/cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d)
find_package(OpenEXR CONFIG REQUIRED)  # the config, not OpenVDB's Find module
find_package(Ceres REQUIRED)  # the triangulator's point refinement (mapper/triangulation)

# Where the real data written by others lives (never copied here). Tests and
# benches read it from there and skip when it is absent; UGS_SHARED_DATA in the
# environment overrides it.
set(UGS_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Real data folder")

add_subdirectory(formats)
add_subdirectory(localizer)
add_subdirectory(mapper)
if(UGS_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(UGS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
