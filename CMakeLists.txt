cmake_minimum_required(VERSION 3.25)
project(dyntex VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# Every dependency is a Debian 12 package (scripts/install-deps.sh); nothing is downloaded at build time.
find_package(OpenImageIO CONFIG REQUIRED)
find_package(OpenColorIO CONFIG REQUIRED PATHS /usr/share/cmake)  # Debian puts its config file directly there
find_package(OpenEXR CONFIG REQUIRED)
find_package(Imath CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(valijson CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(kissfft CONFIG REQUIRED)   # header-only C++ template kissfft.hh is used, with double
find_package(GTest CONFIG REQUIRED)
find_package(Threads REQUIRED)

# Debian 12 packaging bugs: OpenColorIO's config sits directly in /usr/share/cmake, so its
# include path comes out as "/include"; OpenImageIO's names /usr/include/opencv4, which exists
# only with OpenCV installed. Keep only the include folders that exist.
foreach(_t OpenColorIO::OpenColorIO OpenImageIO::OpenImageIO)
  get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
  set(_kept)
  foreach(_d ${_inc})
    if(EXISTS ${_d})
      list(APPEND _kept ${_d})
    endif()
  endforeach()
  list(APPEND _kept /usr/include)
  list(REMOVE_DUPLICATES _kept)
  set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
endforeach()

include(cmake/dyntex.cmake)

enable_testing()

# Libraries, from the bottom of the data flow up (see ../shared/docs/architecture.md).
add_subdirectory(sim)
add_subdirectory(rig)
add_subdirectory(render)
add_subdirectory(formats)
add_subdirectory(tool)
add_subdirectory(pipeline_examples)
add_subdirectory(bench)
add_subdirectory(tests)
