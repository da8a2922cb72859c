# Bench commands: each prints its figures, with a baseline measured in the
# same run (the machine is noisy: compare ratios).
if(TARGET ugs_mapper)
  add_executable(ugs-bench-render bench_render.cc ${CMAKE_SOURCE_DIR}/tests/render/reference_renderer.cc)
  target_include_directories(ugs-bench-render PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_link_libraries(ugs-bench-render PRIVATE ugs_render ugs_mapper ugs_formats TBB::tbb CLI11::CLI11)
  target_compile_definitions(ugs-bench-render PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}")

  add_executable(ugs-bench-fisher bench_fisher.cc)
  target_link_libraries(ugs-bench-fisher PRIVATE ugs_mapper ugs_render ugs_formats TBB::tbb CLI11::CLI11)
  target_compile_definitions(ugs-bench-fisher PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}")
endif()

add_executable(ugs-bench-map-file bench_map_file.cc)
target_link_libraries(ugs-bench-map-file PRIVATE ugs_formats_map CLI11::CLI11)
target_compile_definitions(ugs-bench-map-file PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}")
