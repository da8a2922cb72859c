# formats: file readers/writers, cameras and poses. Three layers: the splat
# readers need only zlib and zstd; the camera/image layer pulls OpenCV and OpenEXR into
# its .cc files only; the map file layer pulls OpenVDB into its one .cc file.
# ugs_formats is all three.
add_library(ugs_formats_splats
  src/gaussians.cc src/ply_compressed.cc src/ply_header.cc src/ply_inria.cc src/scaffold_gs.cc src/splat_io.cc src/spz.cc)
target_include_directories(ugs_formats_splats PUBLIC include PRIVATE src)
# zstd: .spz version 4 stores its streams as zstd frames (gzip before).
find_package(zstd CONFIG REQUIRED)
target_link_libraries(ugs_formats_splats PRIVATE ZLIB::ZLIB zstd::libzstd_shared)

add_library(ugs_formats_cameras
  src/camera.cc src/camera_json.cc src/camera_set.cc src/colmap_model.cc src/image.cc src/json_util.cc
  src/pose.cc src/queries.cc src/results.cc src/transforms_json.cc)
target_include_directories(ugs_formats_cameras PUBLIC include PRIVATE src)
target_link_libraries(ugs_formats_cameras
  PUBLIC Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json ${OpenCV_LIBS} OpenEXR::OpenEXR)
target_include_directories(ugs_formats_cameras SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

# The baked map file (OpenVDB). OpenVDB's headers are heavy and stay in
# src/map_file.cc; the public header does not include them.
# Debian's FindOpenVDB sets BUILD_SHARED_LIBS ON (for Boost's sake): name the
# library type and drop the variable so the rest of this folder is unaffected.
find_package(OpenVDB REQUIRED)
unset(BUILD_SHARED_LIBS)
add_library(ugs_formats_map STATIC src/map_file.cc)
target_include_directories(ugs_formats_map PUBLIC include PRIVATE src)
target_link_libraries(ugs_formats_map
  PUBLIC ugs_formats_splats Eigen3::Eigen
  PRIVATE OpenVDB::openvdb ZLIB::ZLIB)

# OpenVDB for the map tests, which build malformed files with it: imported
# targets are visible in this folder only.
add_library(ugs_openvdb INTERFACE)
target_link_libraries(ugs_openvdb INTERFACE OpenVDB::openvdb)

add_library(ugs_formats INTERFACE)
target_link_libraries(ugs_formats INTERFACE ugs_formats_splats ugs_formats_cameras ugs_formats_map)
