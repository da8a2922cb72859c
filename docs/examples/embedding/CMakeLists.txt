# Built against the installed package, out of this tree:
#   cmake -S docs/examples/embedding -B build-example -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-example
# (tests/package/install_test.sh does exactly this).
cmake_minimum_required(VERSION 3.22)
project(localize_queries LANGUAGES CXX)

find_package(ugs 0.1 REQUIRED)

add_executable(localize_queries localize_queries.cc)
target_link_libraries(localize_queries PRIVATE ugs::localizer)
