# The install rules and the CMake package (find_package(ugs) with the targets
# ugs::formats and ugs::localizer), included by the top CMakeLists.txt.
#
# The runtime is built in-tree as small static archives (one per concern, as
# the tests link them). What is installed is two shared libraries made of
# the objects of those archives: libugs_formats (formats/) and libugs_localizer
# (the renderer, matcher, PnP, retrieval, eval and the Localizer), the second
# linking the first. Shared, so that an embedder links two libraries and
# carries none of their dependencies: the public headers include Eigen and
# the standard library only, so Eigen is the package's one dependency; OpenCV,
# OpenVDB, OpenEXR, TBB, zstd and libzip are needed by the shared libraries
# at run time only (DT_NEEDED), not by the embedder's build. No Ceres: only
# the mapper's triangulation uses it.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(UGS_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/ugs)

function(ugs_shared_library name)
  cmake_parse_arguments(PARSE_ARGV 1 lib "" "EXPORT_NAME" "ARCHIVES;INCLUDES;LINK")
  set(objects "")
  foreach(archive IN LISTS lib_ARCHIVES)
    list(APPEND objects $<TARGET_OBJECTS:${archive}>)
  endforeach()
  add_library(${name} SHARED ${PROJECT_SOURCE_DIR}/cmake/shared_library.cc ${objects})
  # LINK first: its symbols resolve there before any archive is searched. The
  # archives themselves add no objects (theirs are all in already); they are
  # named for their own dependencies (OpenCV, OpenVDB, TBB, ...).
  target_link_libraries(${name} PUBLIC Eigen3::Eigen ${lib_LINK} PRIVATE ${lib_ARCHIVES})
  set(build_includes "")
  foreach(dir IN LISTS lib_INCLUDES)
    list(APPEND build_includes "$<BUILD_INTERFACE:${dir}>")
  endforeach()
  target_include_directories(${name} INTERFACE ${build_includes} $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_definitions(${name} INTERFACE ${UGS_EIGEN_ABI_DEFINITION})
  target_compile_features(${name} INTERFACE cxx_std_20)
  set_target_properties(${name} PROPERTIES OUTPUT_NAME ugs_${lib_EXPORT_NAME} EXPORT_NAME ${lib_EXPORT_NAME}
                                           VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
                                           LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/package/lib)
endfunction()

ugs_shared_library(ugs_formats_shared EXPORT_NAME formats
  ARCHIVES ugs_formats_splats ugs_formats_scaffold ugs_formats_cameras ugs_formats_map
  INCLUDES ${PROJECT_SOURCE_DIR}/formats/include ${PROJECT_BINARY_DIR}/generated/include)
# Linked against libugs_formats, which precedes the formats archives on the
# link line: their symbols resolve there and no second copy is pulled in
# (tests/package/install_test.sh checks the exported symbols).
ugs_shared_library(ugs_localizer_shared EXPORT_NAME localizer
  ARCHIVES ugs_render ugs_pnp ugs_match ugs_retrieval ugs_eval ugs_localizer
  INCLUDES ${PROJECT_SOURCE_DIR}/localizer/include ${PROJECT_SOURCE_DIR}/localizer/render/include
  LINK ugs_formats_shared)

install(TARGETS ugs_formats_shared ugs_localizer_shared EXPORT ugsTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS ugs-loc ugs-map RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY formats/include/ugs localizer/include/ugs localizer/render/include/ugs
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/generated/include/ugs/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/ugs)
install(EXPORT ugsTargets NAMESPACE ugs:: DESTINATION ${UGS_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/ugsConfig.cmake.in ${PROJECT_BINARY_DIR}/package/ugsConfig.cmake
                              INSTALL_DESTINATION ${UGS_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/ugsConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/ugsConfig.cmake ${PROJECT_BINARY_DIR}/package/ugsConfigVersion.cmake
        DESTINATION ${UGS_INSTALL_CMAKEDIR})
