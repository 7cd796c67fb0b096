#pragma once
// The flat picture of a layer stack at rest, straight from the layer images (no cards, no
// rasterising): the renderer's rest reference, and what the readers compare a file's own
// flattened picture with.
#include "dyntex/core/image.hpp"

namespace dyntex {

/// The visible layers composited back to front, canvas-sized premultiplied RGBA in the stack's
/// pixel space: "over" for normal layers, and for the other blend modes the W3C general form on
/// straight colours (Compositing and Blending Level 1, 5.x): co = cs as (1 - ab) + cb ab (1 - as)
/// + as ab B(cb, cs), alpha as "over"; each layer's opacity scales it.
ImageRGBA composite_layers(const LayerStack& stack);

/// One layer of it: `l` (if visible) composited onto `canvas` (canvas px, premultiplied).
void composite_layer(ImageRGBA& canvas, const Layer& l);

}  // namespace dyntex
