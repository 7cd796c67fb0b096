#pragma once
// Pose: what a solve produces at one instant, and forward kinematics from it. Bones keep their
// rest lengths by construction: a pose only rotates bones and moves/scales/mirrors whole trees.
#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>
#include <vector>

#include "dyntex/core/rig.hpp"

namespace dyntex {

struct RootTransform {
    glm::dvec2 translation{0, 0};  ///< px
    double scale = 1.0;            ///< uniform, about the rest root position
    double mirror = 1.0;           ///< +1, or -1 to flip x about the root
};

struct Pose {
    std::vector<double> bone_angle;     ///< rad per bone, world rotation away from rest (see ChannelKind)
    std::vector<RootTransform> roots;   ///< per node; only entries of root nodes are used

    static Pose rest(const RigData& rig);
};

/// Node positions (px) of a pose, by forward kinematics in RigData::bone_order.
std::vector<glm::dvec2> node_positions(const RigData& rig, const Pose& pose);

/// Per bone the 2D affine map (homogeneous 3x3, column vectors, px) that carries rest-pose
/// points rigidly attached to the bone to the posed picture: p' = M * (p, 1).
/// At the rest pose every matrix is the identity. Skinning blends these (linear-blend skinning).
std::vector<glm::dmat3> bone_skinning_matrices(const RigData& rig, const Pose& pose);

}  // namespace dyntex
