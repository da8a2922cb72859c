# formats: file readers/writers, cameras and poses. Three layers: the splat
# readers need only zlib and zstd; the camera/image layer pulls OpenCV and OpenEXR into
# its .cc files only; the map file layer pulls OpenVDB into its one .cc file.
# ugs_formats is all three.
add_library(ugs_formats_splats
  src/gaussians.cc src/ply_compressed.cc src/ply_header.cc src/ply_inria.cc src/scaffold_gs.cc src/splat_io.cc src/splat_model.cc src/spz.cc)
target_include_directories(ugs_formats_splats PUBLIC include PRIVATE src)
# ugs/version.h, generated: every library and program sees it.
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.h.in ${PROJECT_BINARY_DIR}/generated/include/ugs/version.h @ONLY)
target_include_directories(ugs_formats_splats PUBLIC ${PROJECT_BINARY_DIR}/generated/include)
# zstd: .spz version 4 stores its streams as zstd frames (gzip before).
find_package(zstd CONFIG REQUIRED)
target_link_libraries(ugs_formats_splats PRIVATE ZLIB::ZLIB zstd::libzstd_shared nlohmann_json::nlohmann_json)

# Scaffold-GS checkpoint folders (cfg_args, the anchor PLY, TorchScript /
# torch.save MLP archives) without libtorch: libzip opens the archives, a
# pickle machine of our own reads data.pkl.
# pkg-config, not libzip's CMake config: Debian 12's config also imports the
# zipcmp/zipmerge tools and fails where libzip-tools is not installed.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
add_library(ugs_formats_scaffold
  src/cfg_args.cc src/pickle.cc src/scaffold_checkpoint.cc src/scaffold_mlps.cc src/scaffold_ply.cc
  src/torch_archive.cc)
target_include_directories(ugs_formats_scaffold PUBLIC include PRIVATE src)
target_link_libraries(ugs_formats_scaffold PUBLIC ugs_formats_splats PRIVATE PkgConfig::LIBZIP)
# libzip for the scaffold tests, which rewrite archive entries to build
# malformed checkpoints: imported targets are visible in this folder only.
add_library(ugs_libzip INTERFACE)
target_link_libraries(ugs_libzip INTERFACE PkgConfig::LIBZIP)

add_library(ugs_formats_cameras
  src/camera.cc src/camera_json.cc src/camera_set.cc src/colmap_model.cc src/image.cc src/inria_cameras.cc src/json_util.cc
  src/pose.cc src/queries.cc src/results.cc src/retrieval_index.cc src/split.cc src/transforms_json.cc)
target_include_directories(ugs_formats_cameras PUBLIC include PRIVATE src)
target_link_libraries(ugs_formats_cameras
  PUBLIC Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json ${OpenCV_LIBS} OpenEXR::OpenEXR)
target_include_directories(ugs_formats_cameras SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

# The map file (OpenVDB). OpenVDB's headers are heavy and stay in the
# src/map_file*.cc files; the public header does not include them.
# Debian's FindOpenVDB sets BUILD_SHARED_LIBS ON (for Boost's sake): name the
# library type and drop the variable so the rest of this folder is unaffected.
find_package(OpenVDB REQUIRED)
unset(BUILD_SHARED_LIBS)
add_library(ugs_formats_map STATIC
  src/map_file.cc src/map_file_field.cc src/map_file_metadata.cc src/map_file_points.cc src/map_file_retrieval.cc
  src/map_file_seal.cc
  src/map_file_voxels.cc src/map_source.cc)
target_include_directories(ugs_formats_map PUBLIC include PRIVATE src)
target_link_libraries(ugs_formats_map
  PUBLIC ugs_formats_splats ugs_formats_cameras Eigen3::Eigen
  PRIVATE ugs_formats_scaffold OpenVDB::openvdb ZLIB::ZLIB nlohmann_json::nlohmann_json)

# OpenVDB for the map tests, which build malformed files with it: imported
# targets are visible in this folder only.
add_library(ugs_openvdb INTERFACE)
target_link_libraries(ugs_openvdb INTERFACE OpenVDB::openvdb)

add_library(ugs_formats INTERFACE)
target_link_libraries(ugs_formats INTERFACE ugs_formats_splats ugs_formats_cameras ugs_formats_map ugs_formats_scaffold)
