# Benchmarks: each bench_<thing>.cpp becomes an executable printing its figures as JSON.
# Run them with scripts/bench.sh; results are recorded in bench/results/.
file(GLOB _bench_src CONFIGURE_DEPENDS bench_*.cpp)
foreach(_src ${_bench_src})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  target_compile_options(${_name} PRIVATE ${DYNTEX_WARNINGS} -Wno-conversion -Wno-missing-field-initializers)
  target_compile_definitions(${_name} PRIVATE DYNTEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(${_name} PRIVATE dyntex_core dyntex_wind dyntex_plant dyntex_walk dyntex_rig
    dyntex_render dyntex_formats_json dyntex_formats_colour dyntex_formats_layers dyntex_formats_exr
    dyntex_formats_gltf dyntex_formats_usd Threads::Threads)
endforeach()
