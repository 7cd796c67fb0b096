#pragma once
// What a render's frames depend on, as a 64-bit key: two renders whose keys are equal make the
// same frame at the same time t, byte for byte. `render --skip-existing` keeps a plate only when
// the key it records (with the plate options: formats/exr plate_render_key) is this render's, so
// a resumed render never mixes in frames made from other inputs (a re-baked motion, a repainted
// layer, a moved node, another shutter).
#include <cstdint>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/render/renderer.hpp"

namespace dyntex::render {

/// XXH64 (OpenImageIO's) over everything Renderer::create() takes that reaches a frame: the
/// canvas, every visible layer (name, box, opacity, blend, clip base, group, pixels), the layer
/// groups, the card meshes, the rig's rest nodes and bones, and the options.
std::uint64_t input_key(const RigData& rig, const LayerStack& stack, const CardSet& cards, const RenderOptions& options);

/// XXH64 over a motion's period, periodicity and every channel's values (not its name or fps:
/// those do not move a bone).
std::uint64_t motion_key(const Motion& motion);

}  // namespace dyntex::render
