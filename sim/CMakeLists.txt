# sim/: the dynamics as libraries with no file, image or logging I/O.
dyntex_library(dyntex_core ${CMAKE_CURRENT_SOURCE_DIR}/core  glm::glm)
dyntex_library(dyntex_wind ${CMAKE_CURRENT_SOURCE_DIR}/wind  dyntex_core)
dyntex_library(dyntex_plant ${CMAKE_CURRENT_SOURCE_DIR}/plant dyntex_core dyntex_wind)
dyntex_library(dyntex_walk ${CMAKE_CURRENT_SOURCE_DIR}/walk  dyntex_core)
