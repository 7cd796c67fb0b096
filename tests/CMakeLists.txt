# One GoogleTest executable per room; tests/<room>/<thing>_test.cpp.
# Each suite links only the rooms it tests (and the readers/writers), so that one room's
# half-finished state does not stop another's tests from building.
set(_formats dyntex_formats_json dyntex_formats_colour dyntex_formats_layers dyntex_formats_exr
  dyntex_formats_gltf dyntex_formats_usd nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO Threads::Threads)
dyntex_test(test_core    core    dyntex_core)
dyntex_test(test_wind    wind    dyntex_wind)
dyntex_test(test_plant   plant   dyntex_plant dyntex_rig dyntex_formats_json)
dyntex_test(test_walk    walk    dyntex_walk dyntex_formats_json)
dyntex_test(test_rig     rig     dyntex_rig)
dyntex_test(test_render  render  dyntex_render dyntex_rig ${_formats})
dyntex_test(test_formats formats dyntex_render dyntex_rig ${_formats})
dyntex_test(test_tool    tool    dyntex_rig dyntex_plant ${_formats})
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
