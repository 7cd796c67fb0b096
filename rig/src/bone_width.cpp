// Bone widths from the image: the perpendicular extents at a bone's nodes and midpoint (the
// stations of the paper's a1..a6, method.md 5), for the plant option thickness_from_image (3.2).
#include <cmath>

#include <glm/geometric.hpp>

#include "dyntex/rig/regions.hpp"

namespace dyntex {

namespace {

constexpr double kStepPx = 0.25;  ///< px, march step along the perpendicular

bool opaque(const Layer& layer, glm::dvec2 canvas, double threshold) {
    const double fx = std::floor(canvas.x - layer.x), fy = std::floor(canvas.y - layer.y);
    if (fx < 0 || fy < 0 || fx >= layer.image.width || fy >= layer.image.height) return false;
    return layer.image.alpha(static_cast<int>(fx), static_cast<int>(fy)) > threshold;
}

/// px from p along dir to the last opaque sample before background (0 if p's next step is background).
double march(const Layer& layer, glm::dvec2 p, glm::dvec2 dir, double threshold, double max_px) {
    double last = 0;
    for (double d = kStepPx; d <= max_px; d += kStepPx) {
        if (!opaque(layer, p + d * dir, threshold)) break;
        last = d;
    }
    return last;
}

}  // namespace

std::vector<double> measure_bone_widths(const RigData& rig, const LayerStack& stack, double alpha_threshold) {
    std::vector<double> out(rig.bones.size(), 0.0);
    const std::vector<int> layer_of = match_layers(rig, stack);
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        const Bone& bone = rig.bones[b];
        if (bone.layer < 0 || bone.layer >= static_cast<int>(layer_of.size()) || layer_of[bone.layer] < 0) continue;
        const Layer& layer = stack.layers[static_cast<std::size_t>(layer_of[bone.layer])];
        const glm::dvec2 a = rig.nodes[bone.from].pos, c = rig.nodes[bone.to].pos;
        const double len = glm::length(c - a);
        if (!(len > 0)) continue;
        const glm::dvec2 dir = (c - a) / len, n(-dir.y, dir.x);
        const double max_px = std::hypot(layer.image.width, layer.image.height);
        double sum = 0;
        int count = 0;
        for (const glm::dvec2 p : {a, 0.5 * (a + c), c}) {
            if (!opaque(layer, p, alpha_threshold)) continue;
            // Each side's last opaque sample falls 0..1 step short of the edge: add one step.
            sum += march(layer, p, n, alpha_threshold, max_px) + march(layer, p, -n, alpha_threshold, max_px) + kStepPx;
            ++count;
        }
        if (count > 0) out[b] = sum / count;
    }
    return out;
}

}  // namespace dyntex
