# ugs_commands: subcommands both programs offer (ugs-map render and ugs-loc
# render), written once. An app library: it reads map files and cameras and
# writes images, which the render library itself does not.
add_library(ugs_commands src/render_command.cc)
target_include_directories(ugs_commands PUBLIC include)
target_link_libraries(ugs_commands PUBLIC ugs_render ugs_formats)
