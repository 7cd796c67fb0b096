#pragma once
// The flat picture of a layer stack at rest, straight from the layer images (no cards, no
// rasterising): the renderer's rest reference, and what the readers compare a file's own
// flattened picture with.
#include <cstddef>
#include <functional>

#include "dyntex/core/image.hpp"

namespace dyntex {

/// The visible layers composited back to front, canvas-sized premultiplied RGBA in the stack's
/// pixel space: "over" for normal layers, and for the other blend modes the W3C general form on
/// straight colours (Compositing and Blending Level 1, 5.x): co = cs as (1 - ab) + cb ab (1 - as)
/// + as ab B(cb, cs), alpha as "over"; each layer's opacity scales it. A LayerGroup composites
/// as one picture: its layers with opacity_in_groups(), and at its top layer, over its layers'
/// box, C = C_below + opacity (C - C_below) (pass through) or its composite G faded onto C_below
/// by its blend mode (isolated; G composited from transparency).
ImageRGBA composite_layers(const LayerStack& stack);

/// The same into `canvas` (canvas-sized, holding what lies below the stack), with layer i drawn
/// as `layer_of(i)` gives it (e.g. a copy converted to another space, valid until the next call;
/// nullptr: drawn as stack.layers[i]). Called once for each visible layer, bottom to top.
void composite_stack(const LayerStack& stack, ImageRGBA& canvas,
                     const std::function<const Layer*(std::size_t)>& layer_of);

/// One layer: `l` (if visible) composited onto `canvas` (canvas px, premultiplied) with its
/// opacity (no group fades).
void composite_layer(ImageRGBA& canvas, const Layer& l);

/// The opacity layer i composites with inside its faded groups: its opacity without their fades
/// (0 when a group is fully transparent).
float opacity_in_groups(const LayerStack& stack, std::size_t i);

}  // namespace dyntex
