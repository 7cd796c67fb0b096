#pragma once
// USD export (.usda text written by dyntex; no USD library is packaged here), following UsdSkel:
// a SkelRoot with a Skeleton (joints parents first, world bindTransforms, local restTransforms),
// a SkelAnimation sampled at every frame of one loop, per card mesh a skinned Mesh with its
// UsdPreviewSurface material reading the layer PNG (written beside the .usda as <stem>_<layer>.png).
// Pointcache mode writes time-sampled mesh points instead (for tools without UsdSkel): a mesh no
// bone moves (a still background) gets its points once; an animated one a sample per frame of one
// loop plus the closing sample (equal to the first when the motion loops). Pointcache meshes hold
// their points in the card's plane (z = 0) and carry the layer's depth as an xformOp:translate
// (a skinned mesh's xformOps would be ignored, so skel meshes keep z in their points).
// A .usdz output is a USDZ package (usdz_package.hpp): the .usda first, then the PNGs, referenced
// by the same relative paths.
#include <functional>
#include <string>
#include <string_view>

#include "dyntex/core/status.hpp"
#include "dyntex/formats/export_scene.hpp"

namespace dyntex {

enum class UsdMode { Skel, PointCache };

/// Pointcache points are written in fixed point with this many decimals (m): rounding moves a
/// point by at most 5e-6 m, 1/20 of the 1e-4 interop tolerance and below 1/1000 px at the usual
/// 100-500 px/m. (Everything else uses the shortest round-trip form.)
inline constexpr int kPointCacheDecimals = 5;

/// Receives the .usda text in order, in pieces of a few hundred KB.
using TextSink = std::function<Status(std::string_view)>;

/// Streams the .usda text to `sink` (deterministic bytes). `texture_stem` names the PNGs:
/// @./<texture_stem>_<mesh>.png@. Returns the first error of the sink.
Status stream_usda(const ExportScene& scene, UsdMode mode, const std::string& texture_stem, const TextSink& sink);

/// The whole .usda text in memory (what stream_usda gives).
std::string usda_text(const ExportScene& scene, UsdMode mode, const std::string& texture_stem);

/// Writes `path`: .usda (and its PNG textures beside it) or .usdz (one package holding both),
/// each file through a temporary name renamed when complete.
Status write_usda(const ExportScene& scene, const std::string& path, UsdMode mode);

}  // namespace dyntex
