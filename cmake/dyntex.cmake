# dyntex_library(NAME DIR DEPS...): a library from DIR/src/*.cpp with public headers in DIR/include.
# Each room (or sub-room) is its own target so that a newcomer finds a feature by folder, and so
# that one half-finished room does not stop the others from building.
set(DYNTEX_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

function(dyntex_library name dir)
  file(GLOB _src CONFIGURE_DEPENDS ${dir}/src/*.cpp)
  if(NOT _src)  # a room not yet filled in still gives a target to link against
    set(_src ${CMAKE_CURRENT_BINARY_DIR}/${name}_empty.cpp)
    file(WRITE ${_src} "// ${name} has no sources yet\n")
  endif()
  add_library(${name} STATIC ${_src})
  target_include_directories(${name} PUBLIC ${dir}/include PRIVATE ${dir}/src)
  target_compile_options(${name} PRIVATE ${DYNTEX_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARGN})
endfunction()

# dyntex_test(NAME DIR DEPS...): one GoogleTest executable from DIR/*_test.cpp.
function(dyntex_test name dir)
  file(GLOB _src CONFIGURE_DEPENDS ${dir}/*_test.cpp)
  if(NOT _src)
    return()
  endif()
  add_executable(${name} ${_src})
  target_compile_options(${name} PRIVATE ${DYNTEX_WARNINGS} -Wno-conversion -Wno-missing-field-initializers)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    DYNTEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DYNTEX_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    DYNTEX_BINARY_DIR="${PROJECT_BINARY_DIR}"
    DYNTEX_TOOL="$<TARGET_FILE:dyntex>")
  include(GoogleTest)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
