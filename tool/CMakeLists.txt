# tool/: the dyntex command line. Thin: parse arguments, call the libraries, map errors to exit codes.
file(GLOB _tool_src CONFIGURE_DEPENDS *.cpp)
add_executable(dyntex ${_tool_src})
target_compile_options(dyntex PRIVATE ${DYNTEX_WARNINGS})
target_compile_definitions(dyntex PRIVATE DYNTEX_VERSION="${PROJECT_VERSION}")
target_link_libraries(dyntex PRIVATE
  dyntex_core dyntex_wind dyntex_plant dyntex_walk dyntex_rig dyntex_render
  dyntex_formats_json dyntex_formats_colour dyntex_formats_layers dyntex_formats_exr
  dyntex_formats_gltf dyntex_formats_usd CLI11::CLI11 Threads::Threads)
