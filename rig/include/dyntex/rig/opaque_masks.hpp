#pragma once
// Opaque masks of a layer stack, built once and shared by the passes that need them (regions,
// card meshes): one read of each layer's float alpha (16 bytes a pixel) instead of one per pass.
// They depend only on the pixels and the threshold, not on the rig, so a caller that computes the
// regions of several rigs (or regions and then cards) on one stack builds them once.
#include <cstdint>
#include <vector>

#include "dyntex/core/image.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/rig/regions.hpp"

namespace dyntex {

struct LayerMask {
    int width = 0, height = 0;       ///< = the layer image's size
    long opaque = 0;                 ///< opaque pixels (alpha > threshold)
    std::vector<std::uint8_t> mask;  ///< per pixel, row-major: 1 opaque, 0 background
    /// per row: first and last opaque column; row_lo = width, row_hi = -1 for an empty row
    std::vector<int> row_lo, row_hi;
    /// Runs of opaque pixels: row y's are runs[2k], runs[2k+1] (first and last column, inclusive)
    /// for k in row_run[y] .. row_run[y+1]-1 (row_run has height+1 entries).
    std::vector<int> runs, row_run;
};

struct OpaqueMasks {
    double alpha_threshold = 1.0 / 255;  ///< opaque = alpha > this
    std::vector<LayerMask> layers;       ///< one per stack layer, in stack order
};

/// Masks of every layer of `stack` (opaque = alpha > alpha_threshold).
OpaqueMasks opaque_masks(const LayerStack& stack, double alpha_threshold);

/// Whether `masks` were made from `stack` (as far as their shape tells): one per layer, each the
/// layer image's size. Error naming the first layer that does not match.
Status masks_match(const OpaqueMasks& masks, const LayerStack& stack);

/// compute_regions() from prebuilt masks (their threshold is used, not opt.alpha_threshold):
/// same result, bit for bit, as compute_regions(rig, stack, opt, report) with that threshold.
/// Error when the masks do not match the stack's layers.
Result<std::vector<RegionMap>> compute_regions(const RigData& rig, const LayerStack& stack,
                                               const OpaqueMasks& masks, const RegionOptions& opt,
                                               std::vector<LayerRegionReport>* report = nullptr);

}  // namespace dyntex
