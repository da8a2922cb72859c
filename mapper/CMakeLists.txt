# mapper: offline map building (import, synthesis, inspection, Fisher baking,
# Scaffold-GS distillation).
# Reuses the runtime's renderer; the runtime never uses the mapper.
add_subdirectory(gradients)
add_subdirectory(triangulation)

add_library(ugs_mapper
  src/bake.cc
  src/disc_cloud_builder.cc
  src/export.cc
  src/image_compare.cc
  src/imperfect_map.cc
  src/import.cc
  src/inspect.cc
  src/procedural_texture.cc
  src/retrieval_bake.cc
  src/scaffold_distill.cc
  src/scaffold_distill_anchors.cc
  src/scaffold_distill_command.cc
  src/scaffold_model_init.cc
  src/synth_layout.cc
  src/synth_scene.cc
  src/synth_trajectory.cc
  src/synth_writer.cc
  src/uncertainty_colours.cc)
target_include_directories(ugs_mapper PUBLIC include PRIVATE src)
target_link_libraries(ugs_mapper PUBLIC ugs_formats ugs_render ugs_retrieval ugs_gradients PRIVATE nlohmann_json::nlohmann_json TBB::tbb)
# OpenCV: the viridis table and the colour bar's labels (uncertainty_colours.cc).
target_link_libraries(ugs_mapper PRIVATE ${OpenCV_LIBS})
target_include_directories(ugs_mapper SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# The distiller drives the decoder with its intermediates (scaffold_decode.h),
# and its offsets must round as the decoder's means do (no FMA contraction).
target_link_libraries(ugs_mapper PRIVATE ugs_render_internal)
set_source_files_properties(src/scaffold_distill_anchors.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")

# The trainer (mapper/training) builds on the mapper's import and writing.
add_subdirectory(training)

add_executable(ugs-map src/main.cc)
target_link_libraries(ugs-map PRIVATE ugs_mapper ugs_training ugs_commands CLI11::CLI11 nlohmann_json::nlohmann_json)
