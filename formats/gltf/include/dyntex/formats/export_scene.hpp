#pragma once
// ExportScene: what the glTF and USD writers need, independent of where it came from (a shot on
// disk, or a test's synthetic rig). Also the geometry both writers share, so that they agree:
// the px -> metre mapping, the joint hierarchy with its rest/bind transforms, per-frame joint
// local transforms, and dyntex's own deformed mesh (the reference the exports must reproduce).
//
// Export space: metres, Y up, cards in XY planes facing +Z.
//   X = (x_px - origin.x) / ppm,  Y = -(y_px - origin.y) / ppm,  Z = layer_order * layer_spacing
// The y flip is a reflection, so an image-space rotation by a (positive: +x towards +y, clockwise
// on screen) is a rotation by -a about +Z in export space.
#include <array>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <string>
#include <vector>

#include "dyntex/core/identifier.hpp"
#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

/// A layer's texture: sRGB-encoded 8-bit straight RGBA, top row first.
struct ExportTexture {
    std::string name;
    int width = 0;
    int height = 0;
    int x = 0;  ///< px, canvas position of the image's left column
    int y = 0;  ///< px, canvas position of its top row
    std::vector<unsigned char> rgba;  ///< width*height*4
    float opacity = 1.0f;             ///< the layer's opacity (glTF baseColorFactor alpha, USD texture scale)
    BlendMode blend = BlendMode::Normal;  ///< carried as metadata only (glTF extras, USD customData)
    std::string group_path;  ///< "Group/Subgroup" of the PSD layer groups it sits in, "" at top
};

struct ExportScene {
    std::string name = "dyntex";
    RigData rig;                        ///< with build_topology() done
    std::vector<CardMesh> meshes;       ///< CardMesh::layer indexes `layers`
    std::vector<ExportTexture> layers;  ///< per LayerStack layer, bottom to top
    /// The groups that composite as one picture (LayerStack::groups: faded, or isolated with a
    /// mode; first/last index `layers`). Each card already carries its groups' fades; these say
    /// how the plates' composite took the group (glTF scene extras, USD scope customData).
    std::vector<LayerGroup> groups;
    Motion motion;
    double pixels_per_metre = 500;      ///< px/m
    double fps = 24;                    ///< frames per second
    double period = 10;                 ///< s, loop length
    int start_frame = 0;                ///< USD time code of t = 0
    int canvas_width = 0;               ///< px
    int canvas_height = 0;              ///< px
    glm::dvec2 origin_px{0, 0};         ///< px mapped to export (0, 0)
    double layer_spacing_m = 0.001;     ///< m, +Z step between consecutive layers (draw order)
    bool rest_only = false;             ///< rig without animation
    /// What the exports lose against the plates, one line each (a layer whose colours its 8-bit
    /// sRGB texture clips), for the tool to print as notes.
    std::vector<std::string> notes;
};

class ColourConfig;

/// The ExportScene of a loaded shot (what `dyntex export` and `run` write, and the benchmark
/// times): its rig with topology, card meshes, layers as sRGB textures through `colour`, scale,
/// loop, origin at the canvas centre on the ground line; `motion` when given (its period wins),
/// else or with `rest_only` the rig at rest. Errors name the shot or layer file.
Result<ExportScene> export_scene_from_shot(const ShotData& shot, const ColourConfig& colour, const LayerStack& stack,
                                           const CardSet& cards, const Motion* motion, bool rest_only);

/// Checks indices and sizes (bones, layers, vertex weights); errors name the layer/vertex.
Status validate_scene(const ExportScene& s);

/// Adds a 4-vertex, 2-triangle unskinned card (all weights 0) for every layer that has a texture
/// but no card mesh (e.g. a still background), so the export shows the whole picture.
void add_still_layer_cards(ExportScene& s);

/// The last key N (keys are 0..N) of the plates' frames (motion_frame_count()): a loop's N
/// frames, key N at t = period equal to key 0; a walk's last frame, the first at or after its
/// end. 0 when rest_only.
int loop_frames(const ExportScene& s);
/// s, time of key k: a loop's k * period / N, a walk's k / fps (the plates' frame times).
double key_time(const ExportScene& s, int k);

/// px (layer `layer`) -> export metres.
glm::dvec3 to_export_space(const ExportScene& s, glm::dvec2 px, int layer);

/// A joint-local (or world) transform as translation, rotation and scale: M = T * R * S.
struct JointTRS {
    glm::dvec3 translation{0, 0, 0};
    glm::dquat rotation{1, 0, 0, 0};  ///< glm order (w, x, y, z)
    glm::dvec3 scale{1, 1, 1};
    glm::dmat4 matrix() const;
};

/// The joint hierarchy: one joint per bone, at the bone's start node, its +X axis along the bone.
struct ExportSkeleton {
    std::vector<int> joint_bone;        ///< joint -> bone (joints in RigData::bone_order: parents first)
    std::vector<int> bone_joint;        ///< bone -> joint
    std::vector<int> parent_joint;      ///< joint -> parent joint or -1
    std::vector<std::string> names;     ///< valid identifiers, unique among siblings
    std::vector<std::string> paths;     ///< "root/child/..." of names (USD joint tokens)
    std::vector<glm::dmat4> bind_world; ///< world transform at rest (column vectors)
    std::vector<JointTRS> rest_local;   ///< local transform at rest
    std::vector<double> rest_angle;     ///< rad about +Z, per joint: its bone's rest direction
};

ExportSkeleton build_export_skeleton(const ExportScene& s);

/// Joint-local transforms at time t (s): non-root joints rotate about +Z only (their local
/// translation is the rest one), root joints also carry the root similarity (translation,
/// uniform scale, mirror as scale.x = -scale).
std::vector<JointTRS> joint_locals_at(const ExportScene& s, const ExportSkeleton& k, double t);

/// Per card vertex after dropping unused slots, merging repeated bones and renormalising in
/// float32 so the four weights sum to 1 (joint slots hold JOINT indices). `skinned` is false when
/// every weight of the mesh is 0 (a still card).
struct SkinWeights {
    bool skinned = false;
    std::vector<std::array<int, 4>> joints;
    std::vector<std::array<float, 4>> weights;
};
SkinWeights export_weights(const ExportScene& s, const ExportSkeleton& k, const CardMesh& m);

/// Rest positions (export metres) of a card's vertices.
std::vector<glm::dvec3> rest_points(const ExportScene& s, const CardMesh& m);

/// dyntex's own deformation at time t: v = sum_b w_b M_b (rest, 1) with M_b from
/// bone_skinning_matrices(rig, motion.evaluate(t)) (the renderer's skinning), in export metres.
std::vector<glm::dvec3> deformed_points(const ExportScene& s, const CardMesh& m, double t);

/// The glTF alpha mode a texture needs: "OPAQUE" (alpha all 255), "MASK" (alpha only 0/255) or
/// "BLEND" (soft edges, the usual painted card).
std::string alpha_mode_for(const ExportTexture& tex);

/// PNG bytes of a texture (no gAMA/cHRM/iCCP chunks: the validator warns on them).
Result<std::vector<unsigned char>> encode_png(const ExportTexture& tex);

/// Layer names of the scene's card meshes as unique identifiers, in mesh order.
std::vector<std::string> mesh_names(const ExportScene& s);

/// Where each mesh goes in a hierarchy of its layer's groups (USD scopes): per mesh, one
/// identifier per group of its layer's group_path, outermost first ("Trees/Left" -> {"Trees",
/// "Left"}; empty at top). A group has one identifier wherever it appears, unique against every
/// mesh name and the root's own children (Rig, Anim, Looks), so no two siblings share a name.
std::vector<std::vector<std::string>> group_scopes(const ExportScene& s, const std::vector<std::string>& mesh_names);

/// The order to write the meshes in so that each group's meshes and subgroups come together
/// (a group is written once), with meshes and groups at one level in the order of their first
/// mesh: mesh order itself when every group's layers are contiguous, as in a PSD.
std::vector<std::size_t> grouped_mesh_order(const std::vector<std::vector<std::string>>& scopes);

/// Writes JSON {"times": [...], "meshes": [{"name", "layer", "points": [[x,y,z]...] per time}]}
/// of deformed_points at the given key indices: what tests compare the exports against.
Status write_points_dump(const ExportScene& s, const std::vector<int>& keys, const std::string& path);

}  // namespace dyntex
