# One GoogleTest executable per room; tests/<room>/<thing>_test.cpp.
set(_all dyntex_core dyntex_wind dyntex_plant dyntex_walk dyntex_rig dyntex_render
  dyntex_formats_json dyntex_formats_colour dyntex_formats_layers dyntex_formats_exr
  dyntex_formats_gltf dyntex_formats_usd nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO Threads::Threads)
dyntex_test(test_core    core    ${_all})
dyntex_test(test_wind    wind    ${_all})
dyntex_test(test_plant   plant   ${_all})
dyntex_test(test_walk    walk    ${_all})
dyntex_test(test_rig     rig     ${_all})
dyntex_test(test_render  render  ${_all})
dyntex_test(test_formats formats ${_all})
dyntex_test(test_tool    tool    ${_all})
# Checks by the formats' reference tools (glTF-Validator, usd-core, exrheader, oiiotool) live in
# tests/interop/ as scripts; they are registered here when present.
file(GLOB _interop CONFIGURE_DEPENDS interop/test_*.py)
foreach(_py ${_interop})
  get_filename_component(_n ${_py} NAME_WE)
  add_test(NAME interop.${_n}
    COMMAND ${PROJECT_SOURCE_DIR}/.tools/venv/bin/python -m pytest -q ${_py}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(interop.${_n} PROPERTIES
    ENVIRONMENT "DYNTEX_TOOL=$<TARGET_FILE:dyntex>;DYNTEX_SOURCE_DIR=${PROJECT_SOURCE_DIR};DYNTEX_BINARY_DIR=${PROJECT_BINARY_DIR}"
    TIMEOUT 1200)
endforeach()
