#pragma once
// Skeleton -> branches (method.md 3.5): each branch is a chain of bones, a clamped-free beam
// clamped on its parent branch (or on the ground at a root) at its start node.
#include <vector>

#include "dyntex/core/rig.hpp"

namespace dyntex {

struct Branch {
    std::vector<int> bones;   ///< bone indices from the clamp to the tip
    std::vector<int> nodes;   ///< nodes[0] = start (clamp) node, nodes[i + 1] = end node of bones[i]
    int parent = -1;          ///< index of the parent branch, -1 for a branch clamped at a root
    int parent_node = -1;     ///< position in the parent's `nodes` where this branch is clamped
    int group = 0;            ///< index into RigData::groups (that of its first bone)
    int depth = 0;            ///< 0 for root branches
    double length_px = 0;     ///< px, rest arc length
};

/// Branches of a rig whose topology is built (build_topology), parents before children.
/// At a node where several bones start, the bone of the incoming bone's group that turns least
/// continues the chain (a culm stays one beam through the nodes its side branches start from);
/// every other bone starting there opens a child branch. Every root clamps its branches.
std::vector<Branch> extract_branches(const RigData& rig);

}  // namespace dyntex
