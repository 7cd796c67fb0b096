#pragma once
// Renderer: card meshes deformed by linear-blend skinning, texture-mapped from their layers,
// anti-aliased and composited back to front in scene-linear float (method.md 5.4, Fig. 8).
// Plain buffers only: no file I/O.
//
// Conventions
// - Pixels: canvas px, x right, y DOWN, pixel (i, j) covers [i, i+1) x [j, j+1); its centre is
//   (i + 0.5, j + 0.5). Card uv (0..1) has its origin at the top-left CORNER of the layer image,
//   so texel k's centre is at u = (k + 0.5) / width.
// - Coverage: every pixel is sampled at 16 fixed sub-pixel points (an n-rooks pattern) where a
//   triangle edge passes through it, with vertices snapped to 1/256 px and exact integer edge
//   functions under the top-left fill rule, so triangles sharing an edge split every sub-sample
//   exactly between them: no cracks, no double-covered seams. Inside a layer its triangles'
//   coverage x texture colour is summed; where the summed alpha (sum of coverage x texture
//   alpha) exceeds 1 (overlapping cards, folds) the pixel is divided by it, so a partly
//   transparent card edge over another card does not pale the pixel; layers are
//   then composited with "over". Pixels deep inside a triangle take a coverage of exactly 1.
// - Texture: one sample per pixel at the pixel centre; bilinear, and trilinear from a box-filtered
//   mip pyramid where a triangle minifies its texture. Outside the layer image it is transparent.
//   A card must cover the whole pixel squares of its layer's non-transparent texels for the
//   rest render to reproduce the layer exactly.
// - Motion vectors (px per frame, image axes, y down): forward = where the surface under this
//   pixel is at t + 1/fps minus where it is at t; backward = where it was at t - 1/fps minus
//   where it is at t. Both come from the continuous motion: every vertex is skinned at t and
//   t +- 1/fps, and the per-vertex differences are interpolated over the triangle. A layer's
//   vector is its (coverage x texture alpha)-weighted mean; the composite's is the mean of the
//   MOVING layers' vectors weighted by their visible share (alpha through "over"): still layers
//   never move and do not dilute it, so an anti-aliased leaf edge over the background carries
//   the leaf's vector; a pixel where no moving layer shows has zero vectors. (The EXR writer
//   turns these into Nuke's y-up forward.v/backward.v.)
// - Motion blur: the image is the mean of `blur_samples` whole renders (each composited) at
//   t + (s + 0.5) / S * shutter - shutter / 2 + offset * shutter / 2, shutter = angle / 360 / fps
//   (offset 0: centred on the frame time t); so is each layer image and each ID share. The
//   vectors are the sharp frame's at t.
// - Hidden layers (visible = false) are not drawn. Layer opacity scales the layer image. A layer's
//   blend mode (BlendMode: normal, multiply, screen, add) combines its colour with the composite
//   below; alpha and vectors composite as "over" whatever the mode.
// - Influences naming no valid bone (index outside the rig) keep their share of the vertex at
//   rest, so a layer whose mesh has no bones stays still. A layer without any mesh is drawn
//   at rest too.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex::render {

struct RenderOptions {
    double fps = 24.0;              ///< frames per second: one frame of motion vectors = 1/fps s
    bool layer_images = true;       ///< also return each layer's own image
    bool motion_vectors = true;     ///< forward and backward vectors
    double shutter_angle_deg = 0;   ///< degrees; 0 = no motion blur
    int blur_samples = 8;           ///< sub-frame samples when the shutter is open
    /// Where the shutter lies about the frame time t, -1 to 1 (Houdini's shutter offset): 0
    /// centred on t, 1 opens at t, -1 closes at t.
    double shutter_offset = 0;
    /// Output px per canvas px (a proxy render: 0.5 gives a half-size frame), 0 < scale <= 4.
    /// The frame is lround(canvas x scale) px a side; the deformed meshes are mapped onto it (each
    /// axis by its own exact factor, output size / canvas size), so textures are filtered as any
    /// minification is and motion vectors come out in the frame's own px.
    double scale = 1.0;
    /// Canvas px drawn beyond each edge of the canvas (0..4096): the frame grows by
    /// lround(overscan x scale) frame px a side, and paint and motion past the canvas edge (a
    /// layer larger than the canvas, a branch swaying out of it) land there, for a compositor's
    /// reframing, shake or distortion. The canvas itself is drawn as without overscan.
    int overscan = 0;
    /// ID mattes (id_matte.hpp): this many (id, share) ranks a pixel in FrameImage::id_matte,
    /// 0..16 (0: none; Cryptomatte suggests 6). The layer images are then made too.
    int id_matte_ranks = 0;
    /// With id mattes: each stack layer's id (LayerStack::layers order; formats' cryptomatte_id()
    /// of its name); layers sharing an id make one matte.
    std::vector<float> layer_ids;
};

/// One layer of a rendered frame, over its bounding box (the EXR part's data window). Positions
/// and sizes here and in FrameImage are in the frame's px: canvas px times RenderOptions::scale,
/// from the frame's top-left pixel (with overscan, FrameImage::overscan px left of and above the
/// canvas's).
struct LayerFrame {
    int layer = 0;        ///< index into LayerStack::layers
    std::string name;
    int x = 0;            ///< px, canvas column of image's left edge
    int y = 0;            ///< px, canvas row of its top edge
    ImageRGBA image;      ///< premultiplied, opacity applied; may be 0x0 when nothing is drawn
    std::vector<float> forward, backward;  ///< 2 floats (dx, dy) per pixel of `image`, px/frame
    BlendMode blend = BlendMode::Normal;   ///< how the composite took it (the EXR part says so)
};

struct FrameImage {
    int width = 0;        ///< px, canvas (times RenderOptions::scale), plus the overscan on both sides
    int height = 0;
    int overscan = 0;     ///< px beyond each canvas edge: the canvas is [overscan, width - overscan)
    ImageRGBA composite;  ///< full canvas, premultiplied scene-linear
    std::vector<float> forward, backward;  ///< full canvas, 2 floats (dx, dy) per pixel, px/frame
    std::vector<LayerFrame> layers;        ///< visible layers, bottom to top (if layer_images or id mattes)
    /// With RenderOptions::id_matte_ranks R: 2 R floats a pixel, (id, share) by share, highest
    /// first (id_mattes()).
    std::vector<float> id_matte;
};

/// Skinned vertex positions (px) of one mesh: p' = sum_i w_i M_i (p, 1) (linear-blend
/// skinning, method.md 5.4), with invalid bones' shares left at rest.
void skin_vertices(const CardMesh& mesh, const std::vector<glm::dmat3>& bone_matrices,
                   std::vector<glm::dvec2>& out);

class Renderer {
public:
    /// Checks the meshes against the stack and rig (layer, bone and vertex indices, uv) and
    /// prepares the textures (mip pyramids). The stack and rig are copied.
    static Result<Renderer> create(const RigData& rig, const LayerStack& stack, const CardSet& cards,
                                   const RenderOptions& options);

    /// The frame at time t (s) of `motion`.
    [[nodiscard]] FrameImage render(const Motion& motion, double t) const;
    /// Same, into a caller's buffers (reused across frames: no reallocation once sized).
    void render_into(const Motion& motion, double t, FrameImage& out) const;
    /// The frame of one explicit pose (motion vectors zero, no blur); Pose::rest for --rest.
    void render_pose(const Pose& pose, FrameImage& out) const;

    /// Bytes one frame in flight holds (its FrameImage, and with motion blur the worker's
    /// accumulators): an estimate from the frame size and the layers' boxes at rest grown for
    /// their sway, for deciding how many frames may render at once.
    [[nodiscard]] std::size_t frame_bytes() const;
    [[nodiscard]] int width() const;     ///< the frame's, with the overscan
    [[nodiscard]] int height() const;
    [[nodiscard]] int overscan() const;  ///< frame px beyond each canvas edge
    [[nodiscard]] const RenderOptions& options() const;

    Renderer(Renderer&&) noexcept;
    Renderer& operator=(Renderer&&) noexcept;
    ~Renderer();

private:
    struct Impl;
    explicit Renderer(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

/// Workers for `count` frames on `threads` (0 = hardware concurrency): never more than the
/// frames, at least one (what render_frames runs).
int worker_count(int threads, long count);

/// How many frames may render at once: `wanted` (>= 1), fewer when that many frames of
/// `frame_bytes` each would not fit in `budget` bytes, never fewer than one.
int frames_at_once(int wanted, std::size_t frame_bytes, std::size_t budget);

/// Renders frames 0..count-1 on `threads` workers (0 = hardware concurrency), each frame
/// computed by one worker alone so the results do not depend on the thread count. `time_of`
/// gives frame i's time (s); `sink(i, frame)` is called from the worker (concurrently for
/// different i); a sink's error stops the work (frames already started finish) and is returned
/// (the one of the lowest frame index, so the answer does not depend on the thread count).
Status render_frames(const Renderer& renderer, const Motion& motion, long count,
                     const std::function<double(long)>& time_of,
                     const std::function<Status(long, const FrameImage&)>& sink, int threads);

}  // namespace dyntex::render
