# ugs_training: maps from posed photos (ugs-map train): the photos, initial
# points to anchors, the Scaffold-GS training loop with its anchor growing
# and pruning, and the image metrics of a trained map.
add_library(ugs_training
  src/anchor_adjust.cc
  src/gaussian_trainer.cc
  src/point_knn.cc
  src/scaffold_init.cc
  src/scaffold_trainer.cc
  src/train_command.cc
  src/train_state.cc
  src/training_common.cc
  src/train_progress.cc
  src/training_photos.cc
  src/view_metrics.cc)
target_include_directories(ugs_training PUBLIC include PRIVATE src)
target_link_libraries(ugs_training PUBLIC ugs_formats ugs_render ugs_mapper ugs_triangulation nlohmann_json::nlohmann_json
                                   PRIVATE ugs_gradients ugs_render_internal TBB::tbb)
target_compile_options(ugs_training PRIVATE -O3)
