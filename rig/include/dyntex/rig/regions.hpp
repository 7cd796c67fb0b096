#pragma once
// Image <-> skeleton correspondence (method.md 5, paper Fig. 6) and the card meshes built on it.
// Plants (bones without `rect`): per bone the six points a1..a6 found by marching perpendiculars
// from its two nodes and its midpoint until background; at a joint the parent and its main
// (straightest) child share the angle-bisector edge, so they meet without gap or overlap. Every
// opaque pixel outside all regions goes to the nearest bone of its layer: nothing is lost.
// People (bones with `rect`): one overlapping rectangle per bone (Fig. 6b).
//
// Layers WITHOUT bones (e.g. "background"): build_cards still returns a mesh for them (the
// renderer draws every visible layer from its mesh), but its vertices have NO influences: all
// four weights are 0 (bone slots 0). Skinning rule: a vertex whose weights sum to 0 stays at its
// rest position (use skin_vertex() below, which applies it). Use mesh_is_static() to tell.
// Bone vertices always have weights summing to 1 (up to 4 influences, largest first).
#include <array>
#include <cstdint>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

struct RegionOptions {
    double alpha_threshold = 1.0 / 255;  ///< opaque = alpha > this
    double grid_px = 4;                  ///< px, card mesh cell size on rigged layers
    double still_grid_px = 32;           ///< px, cell size on layers without bones (they never move)
    double blend_px = 6;                 ///< px, half-width of the weight blend across a joint
};

/// Per layer of the stack: what the correspondence found.
struct LayerRegionReport {
    std::string layer;
    int bones = 0;
    int branches = 0;            ///< chains root->tip: tips (bones with no child) of the layer
    long opaque_pixels = 0;
    long covered_pixels = 0;     ///< opaque pixels with a primary bone (== opaque when bones > 0)
    long region_pixels = 0;      ///< opaque pixels inside some a1..a6 / rect region (before nearest fill)
    long overlap_pixels = 0;     ///< opaque pixels inside two or more plant regions (diagnostic)
    /// Opaque pixels inside one plant bone's outline and the region of another bone of the layer
    /// that shares no node with it: parts crossing in one flat layer. Each pixel goes to one of
    /// them, and the other's paint there does not exist, so they tear apart when they move
    /// (method.md 5.1 asks for overlapping parts on separate layers).
    long crossing_pixels = 0;
    /// crossing_pixels / opaque_pixels (0 when the layer has no opaque pixel).
    [[nodiscard]] double crossing_share() const {
        return opaque_pixels > 0 ? static_cast<double>(crossing_pixels) / static_cast<double>(opaque_pixels) : 0.0;
    }
    double coverage = 0;         ///< covered / opaque (1 when the layer has no opaque pixel)
    double seconds = 0;
};

/// The six points of a plant bone's region, in canvas px: a[0..2] on the +normal side at
/// from-node, midpoint, to-node; a[3..5] on the -normal side at to-node, midpoint, from-node
/// (so a[0..5] is the polygon's outline in order). For rect bones, the four rectangle corners
/// are in a[0], a[2], a[3], a[5] and a[1], a[4] are edge midpoints.
struct BoneRegion {
    int bone = -1;
    std::array<glm::dvec2, 6> a{};
};

/// An allocator whose value-less construct() leaves trivial elements uninitialised, so a
/// full-size map can be sized and then written once (std::vector's resize would zero it first,
/// sending every byte to memory twice).
template <class T>
struct UninitialisedAllocator : std::allocator<T> {
    using value_type = T;
    UninitialisedAllocator() noexcept = default;
    template <class U>
    UninitialisedAllocator(const UninitialisedAllocator<U>&) noexcept {}  // NOLINT: rebinding
    template <class U>
    struct rebind { using other = UninitialisedAllocator<U>; };
    template <class U>
    void construct(U* p) noexcept { ::new (static_cast<void*>(p)) U; }
    template <class U, class... A>
    void construct(U* p, A&&... a) { ::new (static_cast<void*>(p)) U(std::forward<A>(a)...); }
};

/// Per layer: the primary bone of every pixel of the layer image.
struct RegionMap {
    int layer = -1;              ///< index into LayerStack::layers
    int width = 0, height = 0;   ///< = the layer image's size
    /// per pixel (row-major, top row first): rig bone index, -1 for background pixels.
    /// EMPTY for a layer without bones (nothing to label; at() gives -1 there).
    std::vector<int, UninitialisedAllocator<int>> bone;
    /// per pixel: 1 if inside some region polygon/rect before the nearest-bone fill (empty as `bone`)
    std::vector<std::uint8_t, UninitialisedAllocator<std::uint8_t>> in_region;
    std::vector<BoneRegion> regions;  ///< the polygons of the layer's bones
    [[nodiscard]] int at(int x, int y) const {
        return bone.empty() ? -1 : bone[static_cast<std::size_t>(y) * width + x];
    }
};

/// Regions of every layer of `stack` (one RegionMap per stack layer, in stack order; layers
/// without bones get an empty map). Cost: one pass over each rigged layer's alpha, then work in
/// proportion to its opaque pixels (row spans) and region areas; a boneless layer's alpha is read
/// only when a report is asked for. Errors: a bone naming a layer the stack lacks, a rig whose
/// topology is broken.
Result<std::vector<RegionMap>> compute_regions(const RigData& rig, const LayerStack& stack,
                                               const RegionOptions& opt,
                                               std::vector<LayerRegionReport>* report = nullptr);

/// Card meshes, one per stack layer with any opaque pixel (in stack order; CardMesh::layer is the
/// stack index). Cells of grid_px over the layer image that hold an opaque pixel, clipped to the
/// image (a boneless layer's are dilated by one cell); rest = canvas px, uv = rest mapped into the
/// layer image, so at the rest pose the meshes reproduce each layer exactly, every pixel drawn by
/// exactly one cell. Each cell is bound to its most frequent bone; neighbouring cells share
/// vertices only when their bones are the same or meet at a joint (parent/child, siblings from
/// one node), elsewhere each side has its own copy of the corner (same rest position), so
/// unrelated parts separate instead of stretching triangles across the gap. A cell holding pixels
/// of two classes of unrelated bones is cut in two by the straight line that best separates
/// them (each piece bound to its class; pixels beside the line may go with the other side); one
/// of three or more classes is drawn as 1 px high strips over its opaque pixels, each bound to
/// its pixels' bone (T-junctions with the whole cells around both). Layers without bones use
/// cells of still_grid_px. The cards follow the region map except for islands: a connected piece
/// of a bone's pixels that its own axis does not cross (a patch of an overlapping leaf that the
/// nearest-axis rule handed over) moves with the label it shares the longest border with. Weights: the primary bone (nearest labelled pixel related to the
/// vertex's cells), blended over blend_px across joints with the parent / children.
/// A clipping mask without bones of its own (Layer::clip_base) gets its base's cards instead,
/// textured from itself (minus triangles over none of its paint), so it moves with its base.
Result<CardSet> build_cards(const RigData& rig, const LayerStack& stack, const RegionOptions& opt,
                            std::vector<LayerRegionReport>* report = nullptr);

/// Same, reusing regions computed by compute_regions().
Result<CardSet> build_cards(const RigData& rig, const LayerStack& stack, const RegionOptions& opt,
                            const std::vector<RegionMap>& regions);

/// Per rig bone its mean width in px (for RigData::bone_width_px and the plant option
/// thickness_from_image, method.md 3.2): at its from-node, midpoint and to-node (the stations of
/// a1..a6, method.md 5) the perpendicular to the bone is marched both ways on the bone's layer
/// until background (alpha <= alpha_threshold or off the image); the station's width is the
/// distance between the last opaque samples, and the bone's width the mean over the stations
/// that stand on an opaque pixel (0 when none does, or the bone's layer is not in the stack).
/// Implemented in bone_width.cpp.
std::vector<double> measure_bone_widths(const RigData& rig, const LayerStack& stack,
                                        double alpha_threshold = 1.0 / 255);

/// The region map as 8-bit straight RGBA (width x height, row-major): each bone its own colour
/// (from its rig index, the same in every layer), pixels the nearest-bone fill gave (outside every
/// a1..a6 region) at 60 % brightness, background and boneless layers transparent. For checking
/// the correspondence by eye (`dyntex rig --regions-png`). Implemented in region_preview.cpp.
std::vector<unsigned char> region_map_rgba8(const RegionMap& m);

/// True when no vertex of the mesh has an influence (a layer without bones).
bool mesh_is_static(const CardMesh& mesh);

/// Linear-blend skinning of one vertex with bone_skinning_matrices(); a vertex with no influence
/// (weights sum 0) stays at rest.
glm::dvec2 skin_vertex(const CardVertex& v, const std::vector<glm::dmat3>& bone_matrices);

}  // namespace dyntex
