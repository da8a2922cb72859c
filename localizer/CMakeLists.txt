# localizer: the runtime. ugs_render is the CPU rasterizer (also used by the
# mapper); ugs-loc is the lean runtime program.
add_library(ugs_render src/rasterizer.cc src/projection.cc src/spherical_harmonics.cc src/render_output.cc src/rasterizer_backward.cc src/projection_jacobian.cc src/tile_lists.cc src/uncertainty_render.cc)
target_include_directories(ugs_render PUBLIC include PRIVATE src)
target_link_libraries(ugs_render PUBLIC ugs_formats PRIVATE TBB::tbb)
# The blending loop relies on vectorisation; these flags do not change its
# results: no -ffast-math, and no FMA contraction, so that the SIMD path and the
# scalar reference agree bit for bit.
target_compile_options(ugs_render PRIVATE -O3 -ffp-contract=off)

file(GLOB UGS_LOC_SOURCES CONFIGURE_DEPENDS src/app/*.cc)
if(UGS_LOC_SOURCES)
  add_executable(ugs-loc ${UGS_LOC_SOURCES})
  target_link_libraries(ugs-loc PRIVATE ugs_render ugs_formats CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(ugs-loc PRIVATE UGS_VERSION="${PROJECT_VERSION}")
endif()
