#pragma once
// glTF 2.0 export of an ExportScene through tinygltf: per card mesh a skinned mesh with its layer
// texture, one skin whose joints mirror the bones, and one animation over exactly one loop.
//   out.gltf -> out.gltf + out.bin + out_<layer>.png beside it
//   out.glb  -> everything embedded (PNG bytes in buffer 0 via bufferViews with mimeType)
#include <string>

#include "dyntex/core/status.hpp"
#include "dyntex/formats/export_scene.hpp"

namespace dyntex {

/// Writes `path` (.gltf or .glb by extension); nothing is left under a final name on failure.
Status write_gltf(const ExportScene& scene, const std::string& path);

}  // namespace dyntex
