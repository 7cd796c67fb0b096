#include "dyntex/core/pose.hpp"

#include <cmath>

namespace dyntex {

Pose Pose::rest(const RigData& rig) {
    Pose p;
    p.bone_angle.assign(rig.bones.size(), 0.0);
    p.roots.assign(rig.nodes.size(), RootTransform{});
    return p;
}

namespace {

glm::dvec2 rotate(glm::dvec2 v, double a) {
    const double c = std::cos(a), s = std::sin(a);
    return {c * v.x - s * v.y, s * v.x + c * v.y};
}

// Root similarity: x -> root_rest + translation + scale * mirror_x * (x - root_rest).
glm::dmat3 root_matrix(glm::dvec2 root_rest, const RootTransform& t) {
    glm::dmat3 m(1.0);
    m[0][0] = t.scale * t.mirror;
    m[1][1] = t.scale;
    const glm::dvec2 offset = root_rest + t.translation - glm::dvec2(t.scale * t.mirror * root_rest.x, t.scale * root_rest.y);
    m[2][0] = offset.x;
    m[2][1] = offset.y;
    return m;
}

}  // namespace

std::vector<glm::dvec2> node_positions(const RigData& rig, const Pose& pose) {
    // Unscaled positions of each tree, then the root similarity.
    std::vector<glm::dvec2> local(rig.nodes.size());
    for (int r : rig.roots) local[r] = rig.nodes[r].pos;
    for (int b : rig.bone_order) {
        const Bone& bone = rig.bones[b];
        const glm::dvec2 rest_vec = rig.nodes[bone.to].pos - rig.nodes[bone.from].pos;
        local[bone.to] = local[bone.from] + rotate(rest_vec, pose.bone_angle[b]);
    }
    std::vector<glm::dvec2> out(rig.nodes.size());
    for (std::size_t n = 0; n < rig.nodes.size(); ++n) {
        const int r = rig.root_of_node[n];
        const RootTransform& t = pose.roots.empty() ? RootTransform{} : pose.roots[r];
        const glm::dmat3 m = root_matrix(rig.nodes[r].pos, t);
        const glm::dvec3 p = m * glm::dvec3(local[n], 1.0);
        out[n] = {p.x, p.y};
    }
    return out;
}

std::vector<glm::dmat3> bone_skinning_matrices(const RigData& rig, const Pose& pose) {
    const std::vector<glm::dvec2> posed_unscaled = [&] {
        Pose unscaled = pose;
        for (auto& r : unscaled.roots) r = RootTransform{};
        return node_positions(rig, unscaled);
    }();
    std::vector<glm::dmat3> out(rig.bones.size(), glm::dmat3(1.0));
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        const Bone& bone = rig.bones[b];
        const double a = pose.bone_angle[b];
        const double c = std::cos(a), s = std::sin(a);
        // p' = R (p - rest_from) + posed_from
        glm::dmat3 m(1.0);
        m[0][0] = c; m[0][1] = s;
        m[1][0] = -s; m[1][1] = c;
        const glm::dvec2 rf = rig.nodes[bone.from].pos;
        const glm::dvec2 pf = posed_unscaled[bone.from];
        m[2][0] = pf.x - (c * rf.x - s * rf.y);
        m[2][1] = pf.y - (s * rf.x + c * rf.y);
        const int r = rig.root_of_node[bone.from];
        const RootTransform& t = pose.roots.empty() ? RootTransform{} : pose.roots[r];
        out[b] = root_matrix(rig.nodes[r].pos, t) * m;
    }
    return out;
}

}  // namespace dyntex
