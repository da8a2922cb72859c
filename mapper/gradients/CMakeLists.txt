# ugs_gradients: everything that differentiates a render, on the mapper side
# (ugs-loc links none of it): the rasterizer's backward pass, the per-view
# Jacobians of the projection, and the diagonal Fisher information.
add_library(ugs_gradients
  src/fisher.cc
  src/projection_jacobian.cc
  src/rasterizer_backward.cc)
target_include_directories(ugs_gradients PUBLIC include)
target_link_libraries(ugs_gradients PUBLIC ugs_render ugs_formats Eigen3::Eigen PRIVATE ugs_render_internal TBB::tbb)
# As the forward: vectorised, and no FMA contraction, so that the replayed
# blending takes the forward's decisions on the same floats.
target_compile_options(ugs_gradients PRIVATE -O3 -ffp-contract=off)
