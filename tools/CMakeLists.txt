# Bench commands and query tools: each prints its figures, with a baseline
# measured in the same run (the machine is noisy: compare ratios). One .cc
# file each, linked against what it names.
function(ugs_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
  target_include_directories(${name} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_compile_definitions(${name} PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}"
                                             UGS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endfunction()

# Libraries for tools and tests only, never linked by the programs:
#   ugs_query_sets   query sets: prior drawing, the GS-CPR conversion, scene scales, exposures
#   ugs_pnp_fixtures synthetic 2D-3D problems (the pnp tests and ugs-bench-pnp)
#   ugs_uncertainty_evidence  the built-in scene's uncertainty experiment
add_library(ugs_query_sets
  query_sets/src/exposure.cc query_sets/src/gscpr_convert.cc query_sets/src/prior_catalog.cc
  query_sets/src/prior_errors.cc
  query_sets/src/query_builder.cc query_sets/src/scene_scale.cc)
target_include_directories(ugs_query_sets PUBLIC query_sets/include)
target_link_libraries(ugs_query_sets PUBLIC ugs_eval ugs_formats_cameras PRIVATE nlohmann_json::nlohmann_json)

add_library(ugs_pnp_fixtures fixtures/src/synthetic_pnp.cc)
target_include_directories(ugs_pnp_fixtures PUBLIC fixtures/include)
target_link_libraries(ugs_pnp_fixtures PUBLIC ugs_pnp ugs_formats_cameras)

add_library(ugs_uncertainty_evidence fixtures/src/uncertainty_evidence.cc)
target_include_directories(ugs_uncertainty_evidence PUBLIC fixtures/include)
target_link_libraries(ugs_uncertainty_evidence PUBLIC ugs_mapper ugs_gradients ugs_render ugs_formats PRIVATE TBB::tbb)

# The query tools (the tests run them).
ugs_tool(ugs-make-queries make_queries.cc ugs_query_sets ugs_eval ugs_formats ${OpenCV_LIBS})
ugs_tool(ugs-convert-gscpr-priors convert_gscpr_priors.cc ugs_query_sets ugs_formats)
ugs_tool(ugs-reexpose-capture reexpose_capture.cc ugs_query_sets ugs_formats ${OpenCV_LIBS})
ugs_tool(ugs-localization-figures localization_figures.cc ugs_localizer ugs_eval ugs_render ugs_formats ${OpenCV_LIBS})

if(NOT UGS_BUILD_TOOLS)
  return()
endif()
# The bench commands.

# Synthetic Scaffold-GS models for the benches (never in a production library).
add_library(ugs_bench_scaffold_models STATIC synthetic_scaffold.cc
                                            ${CMAKE_SOURCE_DIR}/tests/render_support/scaffold_models.cc)
target_include_directories(ugs_bench_scaffold_models PRIVATE ${CMAKE_SOURCE_DIR}/tests)
target_link_libraries(ugs_bench_scaffold_models PUBLIC ugs_render ugs_formats PRIVATE ugs_render_internal)

# Scaffold-GS maps trained from renders of the built-in scene, for the benches
# that measure trained maps.
add_library(ugs_bench_scene_training STATIC scene_training.cc)
target_link_libraries(ugs_bench_scene_training PUBLIC ugs_training ugs_mapper ugs_formats
                                               PRIVATE ugs_triangulation ugs_render)

# The render bench measures against the tests' reference renderer.
ugs_tool(ugs-bench-render bench_render.cc ugs_render ugs_mapper ugs_formats)
target_sources(ugs-bench-render PRIVATE ${CMAKE_SOURCE_DIR}/tests/render_support/reference_renderer.cc
                                        ${CMAKE_SOURCE_DIR}/tests/render_support/real_sh.cc)
target_include_directories(ugs-bench-render PRIVATE ${CMAKE_SOURCE_DIR}/tests)
ugs_tool(ugs-bench-fisher bench_fisher.cc ugs_gradients ugs_mapper ugs_render ugs_formats)
ugs_tool(ugs-bench-scaffold-fisher bench_scaffold_fisher.cc ugs_gradients ugs_mapper ugs_render ugs_render_internal
         ugs_formats ugs_bench_scaffold_models)
ugs_tool(ugs-bench-scaffold bench_scaffold.cc ugs_render ugs_mapper ugs_formats ugs_bench_scaffold_models)
ugs_tool(ugs-bench-map-file bench_map_file.cc ugs_formats_map ugs_formats_scaffold)
ugs_tool(ugs-bench-pnp bench_pnp.cc ugs_pnp ugs_pnp_fixtures ${OpenCV_LIBS})
ugs_tool(ugs-bench-retrieval bench_retrieval.cc ugs_retrieval ugs_mapper ugs_render ugs_formats ${OpenCV_LIBS})
ugs_tool(ugs-bench-localize bench_localize.cc ugs_localizer ugs_mapper ugs_bench_scene_training ugs_eval ugs_query_sets)
ugs_tool(ugs-bench-match bench_match.cc ugs_match ugs_mapper ugs_render)
ugs_tool(ugs-uncertainty-evidence uncertainty_evidence.cc ugs_uncertainty_evidence ugs_mapper ugs_render ugs_formats
         ugs_bench_scene_training)
ugs_tool(ugs-bench-triangulation bench_triangulation.cc ugs_triangulation ugs_formats ${OpenCV_LIBS})
ugs_tool(ugs-bench-train bench_train.cc ugs_training ugs_formats ugs_render ${OpenCV_LIBS})
