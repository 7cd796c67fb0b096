# The deterministic generator of the bundled example art (see pipeline_examples/README.md).
file(GLOB _gen_src CONFIGURE_DEPENDS generator/*.cpp)
if(_gen_src)
  add_executable(dyntex_make_examples ${_gen_src})
  target_compile_options(dyntex_make_examples PRIVATE ${DYNTEX_WARNINGS})
  target_link_libraries(dyntex_make_examples PRIVATE dyntex_core dyntex_plant dyntex_rig dyntex_formats_json dyntex_formats_layers OpenImageIO::OpenImageIO)
endif()

# tests/tool/examples_test.cpp regenerates the examples: build the generator with test_tool
# (deferred, since tests/ is configured after this folder).
function(_dyntex_examples_test_dependency)
  if(TARGET test_tool AND TARGET dyntex_make_examples)
    add_dependencies(test_tool dyntex_make_examples)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL _dyntex_examples_test_dependency)
