# localizer: the runtime. Libraries, each in its own folder of src/ and
# include/ugs/ (render/ and commands/ are self-contained folders):
#   ugs_render    render/    forward-only rasterizer (also used by the mapper)
#   ugs_commands  commands/  the shared `render` subcommand
#   ugs_pnp, ugs_match, ugs_retrieval, ugs_eval, ugs_localizer, and the program ugs-loc.
# The runtime links no gradient code (mapper/gradients): docs/architecture.md.
add_subdirectory(render)
add_subdirectory(commands)

function(ugs_localizer_module name)
  cmake_parse_arguments(PARSE_ARGV 1 module "" "" "SOURCES;LINK")
  add_library(${name} ${module_SOURCES})
  target_include_directories(${name} PUBLIC include PRIVATE src)
  target_include_directories(${name} SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_compile_options(${name} PRIVATE -O3)
  target_link_libraries(${name} ${module_LINK})
endfunction()

# ugs_pnp: minimal solvers, robust absolute pose, refinement (no I/O; OpenCV
# only for the GS-CPR baseline estimator).
ugs_localizer_module(ugs_pnp
  SOURCES src/pnp/correspondence_arrays.cc src/pnp/epnp.cc src/pnp/lm.cc src/pnp/opencv_ransac.cc src/pnp/p3p.cc
          src/pnp/pose_rt.cc src/pnp/refinement.cc src/pnp/sampling.cc src/pnp/upnp_ransac.cc
  LINK PUBLIC ugs_formats_cameras Eigen3::Eigen PRIVATE ${OpenCV_LIBS} TBB::tbb)
# ugs_match: features and 2D-2D matching of the query against renders.
ugs_localizer_module(ugs_match
  SOURCES src/match/detect.cc src/match/feature_options.cc src/match/grey_image.cc src/match/match_features.cc
          src/match/matchers.cc src/match/nearest_neighbours.cc
  LINK PUBLIC ugs_formats_cameras PRIVATE ${OpenCV_LIBS} TBB::tbb)
# ugs_retrieval: global descriptors (VLAD of RootSIFT) of a map's views, and
# the search for a query's nearest views.
ugs_localizer_module(ugs_retrieval
  SOURCES src/retrieval/retrieval.cc src/retrieval/vlad.cc
  LINK PUBLIC ugs_match ugs_formats_cameras PRIVATE ${OpenCV_LIBS} TBB::tbb)
# ugs_eval: pose errors, recalls, the eval report (`ugs-loc eval`). Building
# query sets (prior drawing, the GS-CPR conversion, scene scales) is the
# tools' job: tools/query_sets.
ugs_localizer_module(ugs_eval
  SOURCES src/eval/eval_format.cc src/eval/pose_eval.cc
  LINK PUBLIC ugs_formats_cameras PRIVATE nlohmann_json::nlohmann_json)
# ugs_localizer: lifting, particle refinement, the Localizer API.
ugs_localizer_module(ugs_localizer
  SOURCES src/localize/appearance.cc src/localize/correspondences.cc src/localize/lifting.cc
          src/localize/localize_options.cc src/localize/localize_query.cc src/localize/localizer.cc src/localize/opencv_threads.cc
          src/localize/particle_run.cc src/localize/particles.cc src/localize/photometric_alignment.cc
          src/localize/query_level.cc src/localize/refinement.cc src/localize/renderer_pool.cc
          src/localize/ssim.cc src/localize/verification.cc
  LINK PUBLIC ugs_render ugs_pnp ugs_match ugs_retrieval ugs_formats PRIVATE ${OpenCV_LIBS} TBB::tbb)

add_executable(ugs-loc src/app/eval_command.cc src/app/localize_command.cc src/app/main.cc)
target_link_libraries(ugs-loc PRIVATE ugs_localizer ugs_eval ugs_commands ugs_render ugs_formats CLI11::CLI11
                                      nlohmann_json::nlohmann_json)
