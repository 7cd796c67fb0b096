# formats/: every reader and writer. One library per family of formats.
dyntex_library(dyntex_formats_json   json   dyntex_core nlohmann_json::nlohmann_json valijson)
target_compile_definitions(dyntex_formats_json PUBLIC DYNTEX_SCHEMA_DIR="${PROJECT_SOURCE_DIR}/schemas")
dyntex_library(dyntex_formats_colour colour dyntex_core OpenColorIO::OpenColorIO)
target_compile_definitions(dyntex_formats_colour PUBLIC DYNTEX_DATA_DIR="${PROJECT_SOURCE_DIR}/formats/colour/data")
dyntex_library(dyntex_formats_layers layers dyntex_core dyntex_formats_json dyntex_formats_colour OpenImageIO::OpenImageIO)
dyntex_library(dyntex_formats_exr    exr    dyntex_core dyntex_formats_json dyntex_formats_colour OpenImageIO::OpenImageIO OpenEXR::OpenEXR)
dyntex_library(dyntex_formats_gltf   gltf   dyntex_core dyntex_formats_json TinyGLTF::TinyGLTF OpenImageIO::OpenImageIO)
dyntex_library(dyntex_formats_usd    usd    dyntex_core dyntex_formats_gltf dyntex_formats_json)
