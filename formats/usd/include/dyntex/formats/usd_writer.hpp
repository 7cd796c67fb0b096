#pragma once
// USD export (.usda text written by dyntex; no USD library is packaged here), following UsdSkel:
// a SkelRoot with a Skeleton (joints parents first, world bindTransforms, local restTransforms),
// a SkelAnimation sampled at every frame of one loop, per card mesh a skinned Mesh with its
// UsdPreviewSurface material reading the layer PNG (written beside the .usda as <stem>_<layer>.png).
// Pointcache mode writes time-sampled mesh points instead (for tools without UsdSkel).
#include <string>

#include "dyntex/core/status.hpp"
#include "dyntex/formats/export_scene.hpp"

namespace dyntex {

enum class UsdMode { Skel, PointCache };

/// The .usda text (deterministic: shortest round-trip number formatting). `texture_stem` names
/// the PNGs: @./<texture_stem>_<mesh>.png@.
std::string usda_text(const ExportScene& scene, UsdMode mode, const std::string& texture_stem);

/// Writes `path` (.usda) and its PNG textures, each through a temporary file.
Status write_usda(const ExportScene& scene, const std::string& path, UsdMode mode);

}  // namespace dyntex
