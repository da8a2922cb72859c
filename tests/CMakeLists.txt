include(GoogleTest)

# One executable per area keeps link time down on a 2-core machine.
function(ugs_test_executable name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cc)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE UGS_SHARED_DATA_DIR="${UGS_SHARED_DATA_DIR}"
                                             UGS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

ugs_test_executable(formats_splats_tests formats/splats ugs_formats_splats)
ugs_test_executable(formats_cameras_tests formats/cameras ugs_formats_cameras nlohmann_json::nlohmann_json)
ugs_test_executable(render_tests render ugs_render TBB::tbb)
if(TARGET ugs_mapper)
  ugs_test_executable(mapper_tests mapper ugs_mapper nlohmann_json::nlohmann_json)
endif()
ugs_test_executable(formats_map_tests formats/map ugs_formats_map ugs_openvdb)
