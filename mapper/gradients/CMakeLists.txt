# ugs_gradients: everything that differentiates a render, on the mapper side
# (ugs-loc links none of it): the rasterizer's backward pass, the per-view
# Jacobians of the projection, and the diagonal Fisher information (of
# explicit clouds, and of Scaffold-GS offsets and anchor features), the
# Scaffold-GS decoder's backward pass, a dense Adam, and the L1 + D-SSIM
# training loss.
add_library(ugs_gradients
  src/adam.cc
  src/fisher.cc
  src/photometric_loss.cc
  src/pixel_blend.cc
  src/projection_jacobian.cc
  src/rasterizer_backward.cc
  src/scaffold_backward.cc
  src/scaffold_fisher.cc
  src/scaffold_fisher_view.cc
  src/scaffold_view_jacobian.cc)
target_include_directories(ugs_gradients PUBLIC include)
target_link_libraries(ugs_gradients PUBLIC ugs_render ugs_formats Eigen3::Eigen PRIVATE ugs_render_internal TBB::tbb)
# As the forward: vectorised, and no FMA contraction, so that the replayed
# blending takes the forward's decisions on the same floats.
target_compile_options(ugs_gradients PRIVATE -O3 -ffp-contract=off)
