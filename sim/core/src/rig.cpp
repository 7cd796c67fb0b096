#include "dyntex/core/rig.hpp"

#include <string>

namespace dyntex {

std::string build_topology(RigData& rig) {
    const int n_nodes = static_cast<int>(rig.nodes.size());
    const int n_bones = static_cast<int>(rig.bones.size());
    std::vector<int> bone_ending_at(n_nodes, -1);
    for (int b = 0; b < n_bones; ++b) {
        const Bone& bone = rig.bones[b];
        if (bone.from < 0 || bone.from >= n_nodes || bone.to < 0 || bone.to >= n_nodes)
            return "bone " + std::to_string(b) + " refers to a node that does not exist";
        if (bone.from == bone.to) return "bone " + std::to_string(b) + " starts and ends at the same node";
        if (bone_ending_at[bone.to] >= 0)
            return "node " + std::to_string(bone.to) + " is the end of two bones (" +
                   std::to_string(bone_ending_at[bone.to]) + " and " + std::to_string(b) +
                   "); a branch must start at an existing node instead";
        bone_ending_at[bone.to] = b;
    }
    rig.parent_bone.assign(n_bones, -1);
    for (int b = 0; b < n_bones; ++b) rig.parent_bone[b] = bone_ending_at[rig.bones[b].from];

    rig.roots.clear();
    for (int n = 0; n < n_nodes; ++n)
        if (bone_ending_at[n] < 0) rig.roots.push_back(n);

    // Parents before children: breadth-first from the roots.
    std::vector<std::vector<int>> bones_from(n_nodes);
    for (int b = 0; b < n_bones; ++b) bones_from[rig.bones[b].from].push_back(b);
    rig.bone_order.clear();
    rig.root_of_node.assign(n_nodes, -1);
    std::vector<int> queue;
    for (int r : rig.roots) {
        rig.root_of_node[r] = r;
        queue.push_back(r);
    }
    for (std::size_t head = 0; head < queue.size(); ++head) {
        const int n = queue[head];
        for (int b : bones_from[n]) {
            rig.bone_order.push_back(b);
            rig.root_of_node[rig.bones[b].to] = rig.root_of_node[n];
            queue.push_back(rig.bones[b].to);
        }
    }
    if (static_cast<int>(rig.bone_order.size()) != n_bones)
        return "the bones contain a cycle (some bones cannot be reached from any root)";
    return {};
}

}  // namespace dyntex
