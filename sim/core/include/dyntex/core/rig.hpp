#pragma once
// RigData: the immutable skeleton definition loaded from a rig file (setup data, not state).
// Coordinates are image pixels of the layer stack's canvas, x right, y DOWN.
#include <glm/vec2.hpp>
#include <optional>
#include <string>
#include <vector>

namespace dyntex {

/// Kinematic parameters of a group of branches (method.md 3.2, eqs 10-12).
struct PlantGroup {
    std::string name;
    double f0_hz = 1.0;     ///< Hz, natural frequency of the representative branch
    double tau0_s = 2.0;    ///< s, 1/e decay time of its free-vibration envelope
    double A0 = 0.05;       ///< tip amplitude as a fraction of the representative branch's length
                            ///< under the reference wind (the shot's mean wind speed)
    std::optional<int> representative_bone;  ///< a bone of the representative branch; default: the longest branch
    int modes = 4;          ///< modes per branch
    bool thickness_from_image = false;  ///< scale stiffness by measured width^2 (off = paper)
};

/// A rectangle region for people (method.md 5, Fig. 6b), in the bone's frame.
struct RectRegion {
    double half_width_px = 10;   ///< px either side of the bone's axis
    double extend_start_px = 0;  ///< px beyond the start node (overlap at the joint)
    double extend_end_px = 0;    ///< px beyond the end node
};

struct Bone {
    std::string name;
    int from = -1;   ///< node index where the bone starts (nearer the root)
    int to = -1;     ///< node index where it ends
    int group = 0;   ///< index into RigData::groups
    int layer = 0;   ///< index into RigData::layer_names: the layer whose pixels follow this bone
    std::optional<RectRegion> rect;  ///< user-given rectangle (people); none = automatic plant region
};

struct Node {
    std::string name;
    glm::dvec2 pos{0, 0};  ///< px, image coordinates (y down)
    bool fixed = false;    ///< clamped (roots on the ground)
};

struct RigData {
    std::vector<Node> nodes;
    std::vector<Bone> bones;
    std::vector<PlantGroup> groups;
    /// Names of the layers the bones refer to; match them to a LayerStack by name with
    /// match_layers() (a rig file names layers, it does not know a stack's order).
    std::vector<std::string> layer_names;
    /// px, per bone: its mean width measured from the image (perpendicular extents at its two
    /// nodes and midpoint, marched to background: measure_bone_widths() in dyntex_rig); <= 0 for
    /// a bone where nothing was found. EMPTY = not measured (the rig file does not carry it).
    /// Read by the plant solver only for groups with thickness_from_image (method.md 3.2).
    std::vector<double> bone_width_px;

    // Derived topology (fill with build_topology()).
    std::vector<int> parent_bone;   ///< per bone: the bone ending at its start node, or -1
    std::vector<int> root_of_node;  ///< per node: the root node of its tree
    std::vector<int> roots;         ///< nodes no bone ends at, in node order
    std::vector<int> bone_order;    ///< bones, parents before children
};

/// Fills the derived topology; returns an error message (empty if fine) when the bones do not
/// form a forest (a node reached by two bones, a cycle, an index out of range).
std::string build_topology(RigData& rig);

/// Per entry of rig.layer_names, the index of the LayerStack layer of that name, or -1.
template <class LayerStackT>
std::vector<int> match_layers(const RigData& rig, const LayerStackT& stack) {
    std::vector<int> out(rig.layer_names.size(), -1);
    for (std::size_t i = 0; i < rig.layer_names.size(); ++i)
        for (std::size_t j = 0; j < stack.layers.size(); ++j)
            if (stack.layers[j].name == rig.layer_names[i]) { out[i] = static_cast<int>(j); break; }
    return out;
}

}  // namespace dyntex
