include(GoogleTest)

# Test-only helpers shared by the render, gradient and mapper tests: a slow,
# independent reference renderer (and a float mirror of the production
# arithmetic for the clipping test), random scenes, finite differences.
add_library(ugs_render_test_support STATIC render_support/scaffold_models.cc render_support/random_scene.cc
                                           render_support/real_sh.cc render_support/reference_renderer.cc
                                           render_support/float_mirror_renderer.cc)
target_include_directories(ugs_render_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ugs_render_test_support PUBLIC ugs_render ugs_formats)
target_compile_options(ugs_render_test_support PRIVATE -ffp-contract=off)

# One executable per area keeps link time down on a 2-core machine. Sources
# are listed: a file left out is a build error, not a silently dropped test.
function(ugs_test_executable name)
  cmake_parse_arguments(PARSE_ARGV 1 test "" "" "SOURCES;LINK")
  add_executable(${name} ${test_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_include_directories(${name} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(${name} PRIVATE ${test_LINK} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}"
                                             UGS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

ugs_test_executable(formats_splats_tests
  SOURCES formats/splats/gaussians_test.cc formats/splats/ply_compressed_test.cc formats/splats/ply_header_test.cc
          formats/splats/ply_inria_test.cc formats/splats/real_data_test.cc formats/splats/splat_io_test.cc
          formats/splats/splat_test_util.cc formats/splats/spz_test.cc
  LINK ugs_formats_splats)
ugs_test_executable(formats_cameras_tests
  SOURCES formats/cameras/camera_json_test.cc formats/cameras/camera_test.cc formats/cameras/colmap_model_test.cc
          formats/cameras/distortion_models_test.cc
          formats/cameras/hostile_files_test.cc formats/cameras/image_test.cc formats/cameras/inria_cameras_test.cc formats/cameras/pose_test.cc formats/cameras/queries_test.cc
          formats/cameras/results_test.cc formats/cameras/split_test.cc formats/cameras/test_util.cc formats/cameras/transforms_json_test.cc
  # OpenCV: the distortion models are checked against cv::projectPoints and cv::fisheye.
  LINK ugs_formats_cameras nlohmann_json::nlohmann_json ${OpenCV_LIBS})
ugs_test_executable(formats_map_tests
  SOURCES formats/map/map_errors_test.cc formats/map/map_field_test.cc formats/map/map_round_trip_test.cc
          formats/map/map_scaffold_test.cc formats/map/map_test_util.cc formats/map/map_vdb_fixture_test.cc
  LINK ugs_formats_map ugs_openvdb nlohmann_json::nlohmann_json)
ugs_test_executable(formats_scaffold_tests
  SOURCES formats/scaffold/cfg_args_test.cc formats/scaffold/pickle_test.cc
          formats/scaffold/scaffold_checkpoint_test.cc formats/scaffold/scaffold_errors_test.cc
          formats/scaffold/scaffold_test_util.cc formats/scaffold/torch_archive_test.cc
  LINK ugs_formats_scaffold ugs_libzip nlohmann_json::nlohmann_json)
ugs_test_executable(render_tests
  SOURCES render/rasterizer_test.cc render/scaffold_decoder_test.cc render/spherical_harmonics_test.cc
          render/splat_math_test.cc render/uncertainty_render_test.cc
  LINK ugs_render ugs_render_internal ugs_render_test_support ugs_formats_scaffold nlohmann_json::nlohmann_json
       TBB::tbb)
ugs_test_executable(gradients_tests
  SOURCES gradients/fisher_test.cc gradients/photometric_loss_test.cc gradients/rasterizer_backward_test.cc gradients/scaffold_backward_test.cc
          gradients/scaffold_fisher_test.cc
  LINK ugs_gradients ugs_render_internal ugs_render_test_support TBB::tbb)
ugs_test_executable(mapper_tests
  SOURCES mapper/bake_test.cc mapper/cli_test.cc mapper/export_uncertainty_test.cc mapper/image_compare_test.cc
          mapper/inspect_test.cc
          mapper/render_command_test.cc mapper/scaffold_distill_test.cc mapper/scaffold_map_test.cc
          mapper/synth_scene_test.cc
          mapper/uncertainty_evidence_test.cc
  LINK ugs_mapper ugs_uncertainty_evidence ugs_commands nlohmann_json::nlohmann_json)
ugs_test_executable(pnp_tests
  SOURCES pnp/covariance_test.cc pnp/degenerate_test.cc pnp/epnp_test.cc pnp/opencv_test.cc pnp/p3p_test.cc
          pnp/ransac_test.cc pnp/refinement_test.cc pnp/sampling_test.cc
  LINK ugs_pnp ugs_pnp_fixtures ${OpenCV_LIBS} TBB::tbb)
ugs_test_executable(match_tests
  SOURCES match/features_test.cc match/image_matching_test.cc match/match_features_test.cc
          match/match_test_util.cc match/matcher_test.cc retrieval/retrieval_test.cc retrieval/vlad_test.cc
  LINK ugs_match ugs_retrieval ${OpenCV_LIBS} TBB::tbb)
ugs_test_executable(eval_tests
  SOURCES eval/gscpr_convert_test.cc eval/pose_eval_test.cc eval/prior_errors_test.cc eval/query_builder_test.cc
          eval/make_queries_cli_test.cc eval/scene_scale_test.cc eval/synthetic_priors_test.cc
  LINK ugs_query_sets ugs_eval nlohmann_json::nlohmann_json)
add_dependencies(eval_tests ugs-make-queries ugs-reexpose-capture)
ugs_test_executable(localize_tests
  SOURCES localize/appearance_test.cc localize/embedding_example_test.cc localize/lifting_test.cc
          localize/localizer_contract_test.cc localize/localizer_test.cc
          localize/particles_test.cc localize/photometric_alignment_test.cc localize/retrieval_localize_test.cc
          localize/scaffold_localize_test.cc localize/small_scene.cc
          localize/ugs_loc_cli_test.cc localize/uncertainty_path_test.cc
  LINK ugs_localizer ugs_mapper ugs_uncertainty_evidence ugs_query_sets ugs_eval ${OpenCV_LIBS} nlohmann_json::nlohmann_json TBB::tbb)

ugs_test_executable(training_tests
  SOURCES training/anchor_adjust_test.cc training/trainer_test.cc training/training_photos_test.cc
          training/train_command_test.cc training/train_state_test.cc training/built_map_evidence_test.cc
  LINK ugs_training ugs_mapper ugs_uncertainty_evidence ugs_render_internal nlohmann_json::nlohmann_json TBB::tbb)
# The contract tests reach the renderer pool (localizer/src/localize).
target_include_directories(localize_tests PRIVATE ${CMAKE_SOURCE_DIR}/localizer/src/localize)
target_include_directories(training_tests PRIVATE ${CMAKE_SOURCE_DIR}/mapper/training/src)

# The CLI tests run the programs: building a test builds them.
add_dependencies(mapper_tests ugs-map ugs-loc)
add_dependencies(training_tests ugs-map)
add_dependencies(localize_tests ugs-loc ugs-localization-figures)
ugs_test_executable(triangulation_tests
  SOURCES triangulation/eigen_abi_test.cc triangulation/fox_triangulation_test.cc
          triangulation/synthetic_corner.cc triangulation/triangulation_test.cc
  LINK ugs_triangulation ugs_match ugs_render ugs_formats Ceres::ceres nlohmann_json::nlohmann_json TBB::tbb)

# Every .cc file is in a source list (a file left out would silently not be
# built: tools/check_source_lists.py names it).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME SourceLists.EveryCppFileIsListed COMMAND Python3::Interpreter ${CMAKE_SOURCE_DIR}/tools/check_source_lists.py)

# The installed package and the Python module, on a small built-in scene
# made once (the package_scene fixture). Not under a sanitizer: an embedder's
# program and the Python interpreter are not instrumented.
if(NOT UGS_SANITIZE)
  set(package_scene ${CMAKE_CURRENT_BINARY_DIR}/package_scene)
  add_test(NAME package_scene
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/make_scene.sh $<TARGET_FILE:ugs-map>
                   $<TARGET_FILE:ugs-loc> $<TARGET_FILE:ugs-make-queries> ${package_scene})
  set_tests_properties(package_scene PROPERTIES FIXTURES_SETUP package_scene TIMEOUT 600)
  add_test(NAME package_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/package_install ${package_scene} ${PROJECT_VERSION}
                   "$<$<BOOL:${UGS_BUILD_PYTHON}>:${UGS_PYTHON_EXECUTABLE}>")
  set_tests_properties(package_install PROPERTIES FIXTURES_REQUIRED package_scene TIMEOUT 900)
  if(UGS_BUILD_PYTHON)
    add_test(NAME python_module
             COMMAND ${UGS_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
    set_tests_properties(python_module PROPERTIES FIXTURES_REQUIRED package_scene TIMEOUT 900
                         ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;UGS_TEST_SCENE=${package_scene}")
  endif()
endif()
