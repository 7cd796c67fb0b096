#pragma once
// ID mattes: each layer's share of every pixel of the composite, ranked, as Cryptomatte stores
// them (a compositor picks a layer, or every layer of a group, by name and gets its matte with
// the frame's anti-aliasing and transparency). Plain buffers only: the ids are opaque floats here
// (formats/ makes them from names, cryptomatte_id()).
//
// A layer's share is the alpha it adds to the composite: with "over" (and every blend mode
// composites alpha as "over"), layer i of alpha a_i under the layers above it has
//     c_i = a_i * prod_{j above i} (1 - a_j),
// so the shares of a pixel sum to the composite's alpha. A faded group (LayerGroup: opacity g,
// pass-through or isolated) keeps the backdrop's alpha and adds g times the alpha its members
// add: its members' shares are g * a_j * prod_{k above j in the group} (1 - a_k) * T (T: the
// transmittance above the group), and below it the transmittance is T * (1 - g (1 - P)), P =
// prod over its members of (1 - a_k). Layer parts are drawn times their groups' fades, so a
// member's own alpha is its part's divided by its fade.
// With motion blur the shares are the means over the shutter of each sample's shares
// (add_id_shares() once a sample, weighted, then rank_id_shares()), as the blurred composite is
// the mean of each sample's composite: they still sum to its alpha.
#include <vector>

#include "dyntex/render/renderer.hpp"

namespace dyntex::render {

struct IdMatteLayer {
    const LayerFrame* frame = nullptr;  ///< its image over its box, premultiplied, fades applied
    float id = 0;                       ///< layers with the same id make one matte
    float fade = 1;                     ///< the product of its faded groups' opacities
};

/// A faded group over the layers first..last (indices into the IdMatteLayer list, bottom to top).
struct IdMatteGroup {
    int first = 0, last = -1;
    float opacity = 1;
};

/// Per pixel of a width x height frame, `ranks` (id, share) pairs, 2 x ranks floats a pixel,
/// highest share first (equal shares: the lower id bits first, so the bytes are the same on every
/// run); pairs past the ids that show hold (0, 0). Groups are nested or apart, never partly
/// overlapping. The same as add_id_shares() with weight 1 into fresh sums, then rank_id_shares().
void id_mattes(int width, int height, const std::vector<IdMatteLayer>& layers, const std::vector<IdMatteGroup>& groups,
               int ranks, std::vector<float>& out);

/// Each layer's share of every pixel of a box (in the IdMatteLayer list's order), summed over
/// add_id_shares() calls: a motion-blurred frame's mean over its samples.
struct IdShareSums {
    struct Box { int x = 0, y = 0, w = 0, h = 0; };
    std::vector<Box> boxes;                ///< per layer: the frame px its sums cover
    std::vector<std::vector<float>> sums;  ///< per layer, w x h
    /// Zero sums over each layer's box: its frame's (LayerFrame x, y and image size).
    void reset(const std::vector<IdMatteLayer>& layers);
};

/// Adds weight x each layer's share of each pixel (id_mattes()) to `sums`, whose box for layer i
/// must hold the box of layers[i].frame.
void add_id_shares(int width, int height, const std::vector<IdMatteLayer>& layers, const std::vector<IdMatteGroup>& groups,
                   float weight, IdShareSums& sums);

/// The ranked (id, share) pairs of id_mattes() from summed shares, the layers' ids merged per
/// pixel top layer first.
void rank_id_shares(int width, int height, const std::vector<IdMatteLayer>& layers, const IdShareSums& sums, int ranks,
                    std::vector<float>& out);

}  // namespace dyntex::render
