cmake_minimum_required(VERSION 3.22)
project(ugs_loc LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# The installed shared libraries (cmake/UgsPackage.cmake) and the Python
# module are linked from the same static archives the programs and tests use.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(UGS_NATIVE "Compile for this machine's CPU (-march=native)" ON)
option(UGS_BUILD_TESTS "Build the tests" ON)
option(UGS_BUILD_TOOLS "Build the tools/ bench commands" ON)
option(UGS_BUILD_PYTHON "Build the Python module (pybind11; localizer/python)" ON)
# The sanitizer suite (.ci/run builds it in a second directory): e.g.
# "address,undefined" or "thread". Every target, the libraries from Debian
# excepted, is instrumented; undefined behaviour stops the program.
set(UGS_SANITIZE "" CACHE STRING "Sanitizers to build with (-fsanitize=...), empty for none")
# libFuzzer targets for every reader (tests/fuzz, run by tools/fuzz): builds
# formats/ with ASan + UBSan + coverage and nothing else.
option(UGS_FUZZ "Build only formats/ and the libFuzzer targets in tests/fuzz (clang)" OFF)
if(UGS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "UGS_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++")
  endif()
  set(UGS_SANITIZE address,undefined)  # with the flags below (UGS_SANITIZE)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# No FMA contraction anywhere: the SIMD renderer and its scalar reference
# (in the tests) must round identically.
# -Wno-maybe-uninitialized: GCC 12 false positives inside its AVX-512 headers
# when Eigen is built with -march=native.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -ffp-contract=off)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized)
endif()
if(UGS_NATIVE)
  add_compile_options(-march=native)
endif()
# One Eigen layout whatever the instruction set: a fixed-size Eigen member
# (Rigid3d's quaternion, a 6x6 covariance) is aligned to the largest packet
# the compiler may use, 16 bytes with SSE and 64 with AVX-512, so code built
# with -march=native and a program built without it would disagree on
# sizeof(Rigid3d). The installed package carries the same definition
# (cmake/UgsPackage.cmake), so that embedders agree with the libraries.
# Both bounds: EIGEN_MAX_ALIGN_BYTES alone only caps the static alignment,
# which stays the instruction set's own.
set(UGS_EIGEN_ABI_DEFINITION EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64)
add_compile_definitions(${UGS_EIGEN_ABI_DEFINITION})
if(UGS_SANITIZE)
  add_compile_options(-fsanitize=${UGS_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${UGS_SANITIZE})
  if(UGS_SANITIZE MATCHES "undefined")
    # vptr: Debian's libraries (OpenVDB, OpenCV, TBB) are not instrumented,
    # their types' checks would read uninstrumented vtables. alignment stays
    # recoverable so that tools/sanitizers/ubsan.supp can silence TBB's
    # concurrent_hash_map (a sentinel pointer downcast in its header, inlined
    # into OpenVDB's point tools); UBSAN_OPTIONS halts on everything else.
    add_compile_options(-fno-sanitize=vptr -fsanitize-recover=alignment)
  endif()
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
# Debian's Ceres package names its static archive, built for baseline x86-64
# (Eigen aligned to 16 bytes, glibc malloc taken as aligned). Linked into code
# built with -march=native (AVX-512: 64 bytes) or a sanitizer, its copies of
# Eigen's inline functions merge with ours and the linker keeps one of each:
# Ceres' plain-malloc aligned_malloc then meets our hand-made aligned free,
# which frees a header nobody wrote (heap corruption in `ugs-map train`). The
# shared library keeps its Eigen to itself (it exports no Eigen internals), so
# link that one (tests/triangulation/eigen_abi_test.cc).
get_target_property(UGS_CERES_ARCHIVE Ceres::ceres IMPORTED_LOCATION_RELEASE)
string(REGEX REPLACE "\\.a$" ".so" UGS_CERES_SHARED "${UGS_CERES_ARCHIVE}")
if(UGS_CERES_ARCHIVE MATCHES "\\.a$")
  if(NOT EXISTS "${UGS_CERES_SHARED}")
    message(FATAL_ERROR "Ceres: ${UGS_CERES_ARCHIVE} is a static archive and ${UGS_CERES_SHARED} is missing; "
                        "a static Ceres mixes its Eigen ABI with this project's (install libceres-dev)")
  endif()
  set_target_properties(Ceres::ceres PROPERTIES IMPORTED_LOCATION_RELEASE "${UGS_CERES_SHARED}"
                                                IMPORTED_LOCATION "${UGS_CERES_SHARED}")
endif()

# Where the real data written by others lives (never copied here). Tests and
# benches read it from there and skip when it is absent; UGS_SHARED_DATA in the
# environment overrides it.
set(UGS_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Real data folder")

add_subdirectory(formats)
if(UGS_FUZZ)
  add_subdirectory(tests/fuzz)
  return()
endif()
add_subdirectory(localizer)
add_subdirectory(mapper)
# tools/ holds the query tools and the fixture libraries the tests need as
# well as the benches (UGS_BUILD_TOOLS).
if(UGS_BUILD_TOOLS OR UGS_BUILD_TESTS)
  add_subdirectory(tools)
endif()
if(UGS_BUILD_PYTHON)
  add_subdirectory(localizer/python)
endif()
# The install rules and the exported package (find_package(ugs)).
include(cmake/UgsPackage.cmake)
if(UGS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
