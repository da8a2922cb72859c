# ugs_triangulation: initial points for training from posed photos without
# COLMAP (docs/triangulation.md): pairs from the poses, guided SIFT matching,
# tracks, triangulation and filters, Ceres refinement. Offline only.
add_library(ugs_triangulation
  src/guided_matching.cc
  src/options.cc
  src/pair_selection.cc
  src/point_refinement.cc
  src/track_triangulation.cc
  src/tracks.cc
  src/triangulation.cc
  src/view_geometry.cc)
target_include_directories(ugs_triangulation PUBLIC include PRIVATE src)
target_compile_options(ugs_triangulation PRIVATE -O3)
target_link_libraries(ugs_triangulation PUBLIC ugs_formats_cameras Eigen3::Eigen PRIVATE ugs_match Ceres::ceres TBB::tbb)
