# rig/: layers -> skeletons, regions and card meshes, on plain pixel buffers (no file I/O).
dyntex_library(dyntex_rig . dyntex_core)
