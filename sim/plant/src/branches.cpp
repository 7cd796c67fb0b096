#include "dyntex/plant/branches.hpp"

#include <glm/geometric.hpp>

namespace dyntex {

std::vector<Branch> extract_branches(const RigData& rig) {
    const std::size_t n_nodes = rig.nodes.size();
    std::vector<std::vector<int>> bones_from(n_nodes);
    for (int b = 0; b < static_cast<int>(rig.bones.size()); ++b) bones_from[rig.bones[b].from].push_back(b);
    auto dir = [&](int b) {
        const glm::dvec2 d = rig.nodes[rig.bones[b].to].pos - rig.nodes[rig.bones[b].from].pos;
        const double l = glm::length(d);
        return l > 0 ? d / l : glm::dvec2(0, 0);
    };

    struct Seed { int bone, parent, parent_node, depth; };
    std::vector<Seed> seeds;
    for (int r : rig.roots)
        for (int b : bones_from[r]) seeds.push_back({b, -1, -1, 0});

    std::vector<Branch> out;
    // Breadth-first over branches: a branch's children are seeded while it is traced, and are
    // traced after it, so parents come first.
    for (std::size_t head = 0; head < seeds.size(); ++head) {
        const Seed s = seeds[head];
        Branch br;
        br.parent = s.parent;
        br.parent_node = s.parent_node;
        br.depth = s.depth;
        br.group = rig.bones[s.bone].group;
        br.nodes.push_back(rig.bones[s.bone].from);
        const int self = static_cast<int>(out.size());
        int b = s.bone;
        while (b >= 0) {
            br.bones.push_back(b);
            br.length_px += glm::length(rig.nodes[rig.bones[b].to].pos - rig.nodes[rig.bones[b].from].pos);
            const int end = rig.bones[b].to;
            br.nodes.push_back(end);
            int next = -1;
            double best = -2;
            for (int c : bones_from[end]) {
                if (rig.bones[c].group != rig.bones[b].group) continue;
                const double d = glm::dot(dir(b), dir(c));
                if (d > best) { best = d; next = c; }
            }
            const int pos = static_cast<int>(br.nodes.size()) - 1;
            for (int c : bones_from[end])
                if (c != next) seeds.push_back({c, self, pos, s.depth + 1});
            b = next;
        }
        out.push_back(std::move(br));
    }
    return out;
}

}  // namespace dyntex
