#pragma once
// Automatic skeletons from the layers by thinning (method.md 6: the paper's future work).
// Per layer: opaque mask -> Zhang-Suen thinning -> pixel graph (end points, junctions) -> spurs
// pruned -> chains resampled into bones of about bone_length_px -> roots where a stroke touches
// the ground line (or the layer's lowest opaque row, or a user root) -> bones ordered root->tip.
// A stroke that does not reach the ground hangs from the nearest node of the closest lower layer
// that has a skeleton (leaf -> branch -> culm).
#include <string>
#include <vector>

#include <glm/vec2.hpp>

#include "dyntex/core/image.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

struct AutoSkeletonOptions {
    double bone_length_px = 24;   ///< px, target bone length
    double spur_px = 8;           ///< px, end branches shorter than this are pruned
    double ground_y_px = -1;      ///< px canvas row of the ground; <0: each layer's lowest opaque row
    double alpha_threshold = 0.5; ///< opaque = alpha > this (for the mask to thin)
    std::vector<glm::dvec2> user_roots;  ///< px canvas; a stroke within reach of one roots there
    double ground_tolerance_px = 3;      ///< px: a stroke end this close to the ground is a root
    /// Layers not to rig (besides hidden/empty ones and names like "background", "bg", "sky").
    std::vector<std::string> skip_layers;
};

/// What auto_skeleton did with one layer of the stack.
struct AutoSkeletonLayerReport {
    std::string layer;
    bool rigged = false;
    std::string skipped_because;  ///< why not rigged ("background layer", "hidden", "no opaque pixels", ...)
    int bones = 0;
    int branches = 0;            ///< tips
    int junctions = 0;           ///< nodes where a chain forks
    int components = 0;          ///< separate strokes (trees) found
    int attached = 0;            ///< strokes hung on a lower layer's skeleton
    double seconds = 0;
};

/// Group parameters guessed from a layer name (trunk/culm/stem, branch/twig, leaf/foliage,
/// grass/blade/reed, flower/petal ...; else a generic plant). The group is named `layer_name`.
PlantGroup guess_plant_group(const std::string& layer_name);

/// True (with a reason) when a layer should not get a skeleton: hidden, background-like name,
/// no opaque pixel, or opaque over nearly the whole canvas.
bool layer_is_background(const Layer& layer, const LayerStack& stack, double alpha_threshold,
                         std::string* reason);

/// A rig for the stack: one group per rigged layer (named after it, parameters from its name),
/// bones named "<layer>_<k>", roots fixed, topology built (RigData::bone_order etc. filled).
/// Error when no layer could be rigged.
Result<RigData> auto_skeleton(const LayerStack& stack, const AutoSkeletonOptions& opt,
                              std::vector<AutoSkeletonLayerReport>* report = nullptr);

struct OpaqueMasks;
/// The same from prebuilt opaque masks of the stack (opaque_masks.hpp; their threshold is used,
/// not opt.alpha_threshold): the same rig as auto_skeleton() with that threshold. (The overload
/// above builds them once; the regions' masks use a lower threshold, so they are not these.)
/// Error when the masks do not match the stack's layers.
Result<RigData> auto_skeleton(const LayerStack& stack, const OpaqueMasks& masks, const AutoSkeletonOptions& opt,
                              std::vector<AutoSkeletonLayerReport>* report = nullptr);

}  // namespace dyntex
