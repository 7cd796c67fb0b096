# render/: deform card meshes, rasterise, composite, motion vectors, on plain buffers.
dyntex_library(dyntex_render . dyntex_core dyntex_rig OpenImageIO::OpenImageIO_Util)
# The frame loop: -O3 is ~3 % faster than the build type's -O2 (scripts/bench_ab.sh minima 42.3 vs
# 43.9 ms) with the same bytes (no fast-math; no FMA on the x86-64 baseline).
set_source_files_properties(src/renderer.cpp PROPERTIES COMPILE_OPTIONS "-O3")
