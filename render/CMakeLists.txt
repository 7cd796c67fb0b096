# render/: deform card meshes, rasterise, composite, motion vectors, on plain buffers.
dyntex_library(dyntex_render . dyntex_core dyntex_rig)
