# libFuzzer targets, one per reader (UGS_FUZZ=ON; run with tools/fuzz). Seed
# corpora live in corpus/<target>/.
# One target per source, named after it.
set(UGS_FUZZ_SOURCES
  fuzz_camera_json.cc fuzz_cfg_args.cc fuzz_colmap_binary.cc fuzz_colmap_text.cc fuzz_exr.cc fuzz_inria_cameras.cc fuzz_map_file.cc
  fuzz_pickle.cc fuzz_ply_compressed.cc fuzz_ply_inria.cc fuzz_png.cc fuzz_queries.cc fuzz_results.cc
  fuzz_scaffold_ply.cc fuzz_spz.cc fuzz_torch_unite.cc fuzz_transforms_json.cc)
set(UGS_FUZZ_TARGETS)
foreach(source IN LISTS UGS_FUZZ_SOURCES)
  get_filename_component(target ${source} NAME_WE)
  list(APPEND UGS_FUZZ_TARGETS ${target})
endforeach()
set(UGS_FUZZ_LIBS_fuzz_camera_json ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_cfg_args ugs_formats_scaffold)
set(UGS_FUZZ_LIBS_fuzz_colmap_binary ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_colmap_text ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_exr ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_inria_cameras ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_map_file ugs_formats_map ZLIB::ZLIB TBB::tbb)
set(UGS_FUZZ_LIBS_fuzz_pickle ugs_formats_scaffold)
set(UGS_FUZZ_LIBS_fuzz_ply_compressed ugs_formats_splats)
set(UGS_FUZZ_LIBS_fuzz_ply_inria ugs_formats_splats)
set(UGS_FUZZ_LIBS_fuzz_png ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_queries ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_results ugs_formats_cameras)
set(UGS_FUZZ_LIBS_fuzz_scaffold_ply ugs_formats_scaffold)
set(UGS_FUZZ_LIBS_fuzz_spz ugs_formats_splats)
set(UGS_FUZZ_LIBS_fuzz_torch_unite ugs_formats_scaffold)
set(UGS_FUZZ_LIBS_fuzz_transforms_json ugs_formats_cameras)

foreach(target IN LISTS UGS_FUZZ_TARGETS)
  add_executable(${target} ${target}.cc)
  # formats/src: the internal readers (pickle, cfg_args, scaffold parts).
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/formats/src)
  target_link_libraries(${target} PRIVATE ${UGS_FUZZ_LIBS_${target}})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
add_custom_target(fuzz_targets DEPENDS ${UGS_FUZZ_TARGETS})

# The seeds the project's writers produce (make_seeds.py writes the others).
add_executable(make_seeds make_seeds.cc)
target_link_libraries(make_seeds PRIVATE ugs_formats_cameras ugs_formats_map ugs_formats_splats)
