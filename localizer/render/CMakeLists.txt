# ugs_render: the forward-only renderer, the one the runtime links: EWA
# projection, SH colour, the tile rasterizer, uncertainty compositing, render
# outputs as files, and the per-view Gaussians of a map (view_gaussians.h:
# explicit clouds as they are, Scaffold-GS models decoded per view). Nothing
# here differentiates: gradients live in mapper/gradients (ugs_gradients).
add_library(ugs_render
  src/projection.cc
  src/rasterizer.cc
  src/render_output.cc
  src/scaffold_decoder.cc
  src/scaffold_prefilter.cc
  src/spherical_harmonics.cc
  src/tile_lists.cc
  src/uncertainty_render.cc
  src/view_gaussians.cc)
target_include_directories(ugs_render PUBLIC include PRIVATE internal)
target_link_libraries(ugs_render PUBLIC ugs_formats PRIVATE TBB::tbb)
# The blending loop relies on vectorisation; these flags do not change its
# results: no -ffast-math, and no FMA contraction, so that the SIMD path and the
# scalar reference agree bit for bit.
target_compile_options(ugs_render PRIVATE -O3 -ffp-contract=off)

# The project / depth-sort / tile-bin step's header (internal/), for the
# gradient library: its backward pass must take the forward's blending
# decisions. Not part of the runtime's public API.
add_library(ugs_render_internal INTERFACE)
target_include_directories(ugs_render_internal INTERFACE internal)
target_link_libraries(ugs_render_internal INTERFACE ugs_render)
