# mapper: offline map building (import, synthesis, inspection; later training
# and Fisher baking). May use the runtime's renderer; the runtime never uses it.
file(GLOB UGS_MAPPER_SOURCES CONFIGURE_DEPENDS src/*.cc)
list(FILTER UGS_MAPPER_SOURCES EXCLUDE REGEX "/main\\.cc$")
if(NOT UGS_MAPPER_SOURCES)
  return()
endif()
add_library(ugs_mapper ${UGS_MAPPER_SOURCES})
target_include_directories(ugs_mapper PUBLIC include PRIVATE src)
target_link_libraries(ugs_mapper PUBLIC ugs_formats ugs_render PRIVATE nlohmann_json::nlohmann_json TBB::tbb)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cc)
  add_executable(ugs-map src/main.cc)
  target_link_libraries(ugs-map PRIVATE ugs_mapper CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()
