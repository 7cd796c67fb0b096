#pragma once
// Internal to dyntex_rig: the bone topology the regions and the card meshes share.
#include <algorithm>
#include <vector>

#include <glm/geometric.hpp>

#include "dyntex/core/image.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex::rig_detail {

struct Topo {
    std::vector<int> parent;                 // per bone
    std::vector<std::vector<int>> children;  // per bone: bones starting at its end node
    std::vector<int> main_child;             // per bone: straightest child on the same layer, or -1
    std::vector<int> stack_layer;            // per bone: LayerStack index
};

inline glm::dvec2 dir(const RigData& r, int b) {
    const glm::dvec2 d = r.nodes[r.bones[b].to].pos - r.nodes[r.bones[b].from].pos;
    const double l = glm::length(d);
    return l > 0 ? d / l : glm::dvec2(0, -1);
}
inline glm::dvec2 normal_of(glm::dvec2 u) { return {-u.y, u.x}; }

/// Parents, children, main children and stack layers of the rig's bones on `stack`.
Result<Topo> topology(const RigData& rig, const LayerStack& stack);

inline double smoothstep01(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3 - 2 * x);
}

}  // namespace dyntex::rig_detail
