#include "dyntex/render/renderer.hpp"
#include "dyntex/render/id_matte.hpp"

// How a frame is made (the conventions are in renderer.hpp):
// - create(): checks the meshes; per layer the mip pyramid (build_mips), each triangle's outline
//   edges (outline_edges, drop_clear_outlines); a layer no bone moves ("still") is drawn once, here,
//   into a canvas accumulator (draw_layer -> raster -> finalise).
// - render(): poses the rig, skins every moving mesh (skin_vertices), and the per-vertex vectors.
//   Without motion blur: render_tiled(), band by band (kBinH rows): for each layer bottom to top,
//   the band's triangles are set up (setup_band -> setup_triangle) and drawn tile by tile into
//   small sums (draw_bin -> raster, or raster_pair for two triangles sharing an edge, e.g. a card
//   cell's halves), which are finalised and composited ("over") into the frame;
//   a still layer composites from its accumulator. With motion blur: render_blurred(), the mean of
//   sharp frames (render_tiled()) at the shutter's samples.
// - TriangleRaster::pixel() is the one place where coverage is decided: exact integer edge functions, the
//   top-left rule at pixel centres, and 16 samples only where a band's outline flags say an
//   outline edge may pass.
// The parts of the pixel loop are in their own files of this translation unit: texture.hpp (mip
// levels, bilinear reads), coverage.hpp (triangle set-up, outline edges, TriangleRaster, raster(),
// raster_pair()) and compositing.hpp (finalise_px(), over_px()); this file holds the frame: the
// accumulators and tiles, binning, the band loop, still layers, groups, motion blur and vectors.

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#include <xmmintrin.h>
#endif
#include <limits>
#include <mutex>
#include <thread>

#include "dyntex/core/composite.hpp"
#include "dyntex/core/pose.hpp"
#include "compositing.hpp"
#include "coverage.hpp"
#include "texture.hpp"

namespace dyntex::render {

namespace {

// Per-pixel accumulation of one layer over a box: premultiplied colour * coverage, coverage,
// and coverage * motion vectors. Only tiles of kTile x kTile px that a triangle touched hold
// non-zero data (the rest are zero): a frame resets, finalises and composites just those, so the
// cost follows the drawn area, not the layer's bounding box (bamboo leaves: 0.3 Mpx drawn in a
// 1.2 Mpx box).
constexpr int kTile = 16;
// Screen tiles of render_tiled(), kBinH rows a band (a tile's colour sums: 16 KB, all sums with vectors 40 KB).
// Wide and low: fewer texture, composite and flag rows in flight per tile (measured ~2 %
// faster than 32 x 32; 128 x 8 the same).
constexpr int kBinW = 64, kBinH = 16;
struct Accum {
    int x0 = 0, y0 = 0, w = 0, h = 0;
    std::vector<float> rgba;  // 4 per px
    std::vector<float> cov;   // 1 per px
    std::vector<float> fwd, bwd;  // 2 per px (only with motion vectors)
    int tw = 0, th = 0;                // tiles across, down
    std::vector<std::uint8_t> dirty;   // per tile: holds data
    std::vector<int> tiles;            // dirty tiles in the order first touched
    // Ready for a new layer over [x, x+width) x [y, y+height): all zero. Reuses the buffers
    // (zeroing only the dirty tiles) when the box and the vector choice are unchanged.
    void reset(int x, int y, int width, int height, bool mv) {
        const bool same = x == x0 && y == y0 && width == w && height == h && mv == !fwd.empty() &&
                          cov.size() == static_cast<std::size_t>(w) * h;
        if (same) {
            // Runs of neighbouring dirty tiles along a tile row are cleared row by row in one go.
            std::sort(tiles.begin(), tiles.end());
            for (std::size_t k = 0; k < tiles.size();) {
                std::size_t e = k + 1;
                while (e < tiles.size() && tiles[e] == tiles[e - 1] + 1 && tiles[e] % tw != 0) ++e;
                const int ty = tiles[k] / tw, xa = (tiles[k] % tw) * kTile;
                const int xb = std::min(w, (tiles[e - 1] % tw + 1) * kTile);
                const int n = xb - xa;
                for (int row = ty * kTile; row < std::min(h, ty * kTile + kTile); ++row) {
                    const std::size_t i = static_cast<std::size_t>(row) * w + xa;
                    std::fill_n(&rgba[i * 4], n * 4, 0.0f);
                    std::fill_n(&cov[i], n, 0.0f);
                    if (mv) { std::fill_n(&fwd[i * 2], n * 2, 0.0f); std::fill_n(&bwd[i * 2], n * 2, 0.0f); }
                }
                for (std::size_t q = k; q < e; ++q) dirty[static_cast<std::size_t>(tiles[q])] = 0;
                k = e;
            }
            tiles.clear();
            return;
        }
        x0 = x; y0 = y; w = width; h = height;
        const auto n = static_cast<std::size_t>(w) * h;
        rgba.assign(n * 4, 0.0f);
        cov.assign(n, 0.0f);
        if (mv) { fwd.assign(n * 2, 0.0f); bwd.assign(n * 2, 0.0f); } else { fwd.clear(); bwd.clear(); }
        tw = (w + kTile - 1) / kTile;
        th = (h + kTile - 1) / kTile;
        dirty.assign(static_cast<std::size_t>(tw) * th, 0);
        tiles.clear();
    }
    // Marks the tiles under the canvas pixel box [px0, px1) x [py0, py1) (inside this box).
    void mark(int px0, int px1, int py0, int py1) {
        for (int ty = (py0 - y0) / kTile; ty <= (py1 - 1 - y0) / kTile; ++ty)
            for (int tx = (px0 - x0) / kTile; tx <= (px1 - 1 - x0) / kTile; ++tx) {
                const int t = ty * tw + tx;
                if (!dirty[static_cast<std::size_t>(t)]) { dirty[static_cast<std::size_t>(t)] = 1; tiles.push_back(t); }
            }
    }
    // f(first pixel index, pixel count) for each row of tile t, clipped to the box.
    template <class F>
    void for_tile_rows(int t, F&& f) const {
        const int tx = t % tw, ty = t / tw;
        const int xa = tx * kTile, xb = std::min(w, xa + kTile);
        const int ya = ty * kTile, yb = std::min(h, ya + kTile);
        for (int y = ya; y < yb; ++y) f(static_cast<std::size_t>(y) * w + xa, xb - xa);
    }
};

struct Box {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // [x0, x1) x [y0, y1)
    [[nodiscard]] bool empty() const { return x1 <= x0 || y1 <= y0; }
    void add(const Box& b) {
        if (b.empty()) return;
        if (empty()) { *this = b; return; }
        x0 = std::min(x0, b.x0); y0 = std::min(y0, b.y0);
        x1 = std::max(x1, b.x1); y1 = std::max(y1, b.y1);
    }
};

// The canvas box an accumulator covers (a still layer's: its EXR part's data window).
Box box_of(const Accum& a) { return {a.x0, a.y0, a.x0 + a.w, a.y0 + a.h}; }
Box intersect(const Box& a, const Box& b) {
    return {std::max(a.x0, b.x0), std::max(a.y0, b.y0), std::min(a.x1, b.x1), std::min(a.y1, b.y1)};
}

// Counting sort into `bins` bins, keeping the items' order within a bin: each(put) calls
// put(bin, item) for every bin of every item, in item order (it is called twice). Bin b then
// holds out[start[b] .. start[b + 1]).
template <class T, class Each>
void bin_sort(std::size_t bins, Each&& each, std::vector<int>& start, std::vector<T>& out) {
    start.assign(bins + 1, 0);
    each([&](int b, const T&) { ++start[static_cast<std::size_t>(b) + 1]; });
    for (std::size_t b = 1; b < start.size(); ++b) start[b] += start[b - 1];
    out.resize(static_cast<std::size_t>(start.back()));
    thread_local std::vector<int> fill;
    fill.assign(start.begin(), start.end() - 1);
    each([&](int b, const T& v) { out[static_cast<std::size_t>(fill[static_cast<std::size_t>(b)]++)] = v; });
}

// Pixel box touched by the snapped vertices of a mesh, clipped to the canvas.
// With X, Y: also the snapped coordinates, per vertex.
Box mesh_box(const std::vector<glm::dvec2>& pos, int width, int height, std::vector<std::int64_t>* X = nullptr,
             std::vector<std::int64_t>* Y = nullptr) {
    if (X) { X->resize(pos.size()); Y->resize(pos.size()); }
    if (pos.empty()) return {};
    std::int64_t minx = std::numeric_limits<std::int64_t>::max(), miny = minx;
    std::int64_t maxx = std::numeric_limits<std::int64_t>::min(), maxy = maxx;
    for (std::size_t v = 0; v < pos.size(); ++v) {
        const std::int64_t sx = snap(pos[v].x), sy = snap(pos[v].y);
        if (X) { (*X)[v] = sx; (*Y)[v] = sy; }
        minx = std::min(minx, sx); maxx = std::max(maxx, sx);
        miny = std::min(miny, sy); maxy = std::max(maxy, sy);
    }
    Box b;
    b.x0 = static_cast<int>(std::max<std::int64_t>(0, floor_div(minx)));
    b.y0 = static_cast<int>(std::max<std::int64_t>(0, floor_div(miny)));
    b.x1 = static_cast<int>(std::min<std::int64_t>(width, ceil_div(maxx)));
    b.y1 = static_cast<int>(std::min<std::int64_t>(height, ceil_div(maxy)));
    if (b.empty()) return {};
    return b;
}

// A mesh's texture coordinates in texels of the layer's level 0 (texel k's centre at k), per
// vertex: made once, so a frame's setups read 16 bytes a vertex, not its CardVertex.
std::vector<glm::dvec2> texel_coords(const CardMesh& mesh, const ImageRGBA& base) {
    std::vector<glm::dvec2> st(mesh.vertices.size());
    for (std::size_t v = 0; v < st.size(); ++v)
        st[v] = {mesh.vertices[v].uv.x * base.width - 0.5, mesh.vertices[v].uv.y * base.height - 0.5};
    return st;
}

// Per triangle t, 1 when it shares an edge with triangle t + 1 (a card cell's two halves, a fan's
// neighbours): such pairs are drawn together (raster_pair()).
std::vector<std::uint8_t> shares_next_edge(const CardMesh& mesh) {
    std::vector<std::uint8_t> out(mesh.triangles.size(), 0);
    for (std::size_t t = 0; t + 1 < mesh.triangles.size(); ++t) {
        int common = 0;
        for (int a : mesh.triangles[t])
            for (int b : mesh.triangles[t + 1]) common += a == b;
        out[t] = common == 2;
    }
    return out;
}

Target target_of(Accum& a) {
    return {a.rgba.data(), a.cov.data(), a.fwd.empty() ? nullptr : a.fwd.data(), a.bwd.empty() ? nullptr : a.bwd.data(),
            a.x0, a.y0, a.w, a.h};
}

void finalise(Accum& acc, float opacity) {
    const bool mv = !acc.fwd.empty();
    for (int t : acc.tiles)
        acc.for_tile_rows(t, [&](std::size_t i0, int n) {
            for (std::size_t i = i0; i < i0 + static_cast<std::size_t>(n); ++i) {
                const float c = acc.cov[i];
                if (c <= 0) continue;
                finalise_px(&acc.rgba[i * 4], c, mv ? &acc.fwd[i * 2] : nullptr, mv ? &acc.bwd[i * 2] : nullptr, opacity);
            }
        });
}

}  // namespace

void skin_vertices(const CardMesh& mesh, const std::vector<glm::dmat3>& bone_matrices,
                   std::vector<glm::dvec2>& out) {
    out.resize(mesh.vertices.size());
    const auto nb = static_cast<int>(bone_matrices.size());
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        const CardVertex& cv = mesh.vertices[v];
        const glm::dvec3 rest(cv.rest, 1.0);
        glm::dvec2 p(0.0);
        double used = 0;
        for (int k = 0; k < kMaxInfluences; ++k) {
            const int b = cv.bones[k];
            const double w = cv.weights[k];
            if (w == 0 || b < 0 || b >= nb) continue;
            const glm::dvec3 q = bone_matrices[b] * rest;
            p += w * glm::dvec2(q.x, q.y);
            used += w;
        }
        // p' = sum_i w_i M_i p + (1 - sum_i w_i) p: missing shares stay at rest.
        out[v] = p + (1.0 - used) * cv.rest;
    }
}

struct Renderer::Impl {
    RigData rig;
    RenderOptions opt;
    int width = 0, height = 0;  // px of the frame (the canvas times opt.scale, plus the overscan on both sides)
    double sx = 1, sy = 1;      // frame px per canvas px, per axis
    int overscan = 0;           // frame px beyond each canvas edge: canvas (0, 0) is frame (overscan, overscan)
    struct LayerData {
        int layer = 0;
        std::string name;
        float opacity = 1;  // what it composites with: its opacity inside its faded groups
        float fade = 1;     // its faded groups' opacities: its layer part is drawn x this
        BlendMode blend = BlendMode::Normal;
        std::vector<CardMesh> meshes;  // its card meshes (a rest quad when none was given)
        std::vector<std::vector<std::uint8_t>> outlines;  // per mesh, per triangle: outline_edges()
        std::vector<std::vector<glm::dvec2>> texels;      // per mesh, per vertex: texel_coords()
        std::vector<std::vector<std::uint8_t>> shares_next;  // per mesh, per triangle: shares_next_edge()
        Texture tex;
        // No vertex has a valid influence: the layer looks the same in every pose, so it is
        // rasterised once, at create(), and copied into every frame.
        bool is_static = false;
        Accum still;
        Box rest_box;  // frame px its cards cover at rest (for frame_bytes())
    };
    std::vector<LayerData> layers;  // visible layers, bottom to top
    // Groups that composite as one picture (LayerGroup) over runs of `layers`, by first layer and
    // outer before inner: at `first` the composite under the group's box is kept (and, for an
    // isolated group, cleared); after `last` the group's composite C replaces it by the share
    // `opacity`, C = C_below + opacity (C - C_below), or (isolated) is faded by `opacity` and
    // combined with it by `blend`, vectors as a moving layer's: W = g W_G + (1 - g a_G) W_below,
    // V = g V_G + (1 - g a_G) V_below.
    struct GroupSpan {
        int first, last;
        float opacity;
        bool isolated;
        BlendMode blend;
    };
    std::vector<GroupSpan> groups;
    // The backdrops of open groups over one box: colour (4 a px) and, with vectors, the moving
    // share W (1) and forward, backward sums (2 each), as they were when the group opened.
    struct Backdrop {
        Box box;
        std::vector<float> rgba, w, fwd, bwd;
    };
    // Keeps (`open`) or merges back (`!open`) the backdrop of group gs over box b of a frame's
    // buffers: C rgba (width px a row), W (width px a row from row w_y0; nullptr without vectors),
    // F, B (2 floats a px).
    void backdrop(Backdrop& k, bool open, const GroupSpan& gs, const Box& b, float* C, float* W, int w_y0, float* F,
                  float* B) const {
        const float g = gs.opacity;
        if (open) k.box = b;
        const int n = b.x1 - b.x0;
        if (n <= 0 || b.y1 <= b.y0) return;
        const auto rows = static_cast<std::size_t>(b.y1 - b.y0), m = static_cast<std::size_t>(n);
        if (open) {
            k.rgba.resize(rows * m * 4);
            if (W) { k.w.resize(rows * m); k.fwd.resize(rows * m * 2); k.bwd.resize(rows * m * 2); }
        }
        auto keep_or_fade = [&](float* d, float* saved, std::size_t count) {
            if (open) {
                std::copy_n(d, count, saved);
                if (gs.isolated) std::fill_n(d, count, 0.0f);  // its layers composite onto transparency
            } else {
                for (std::size_t c = 0; c < count; ++c) d[c] = saved[c] + g * (d[c] - saved[c]);
            }
        };
        for (int y = b.y0; y < b.y1; ++y) {
            const std::size_t r = static_cast<std::size_t>(y - b.y0), o = static_cast<std::size_t>(y) * width + b.x0;
            float* const w = W ? W + static_cast<std::size_t>(y - w_y0) * width + b.x0 : nullptr;
            if (open || !gs.isolated) {
                keep_or_fade(C + o * 4, &k.rgba[r * m * 4], m * 4);
                if (!W) continue;
                keep_or_fade(w, &k.w[r * m], m);
                keep_or_fade(F + o * 2, &k.fwd[r * m * 2], m * 2);
                keep_or_fade(B + o * 2, &k.bwd[r * m * 2], m * 2);
                continue;
            }
            for (std::size_t x = 0; x < m; ++x) {
                float* c = C + (o + x) * 4;
                float L[4];
                for (int ch = 0; ch < 4; ++ch) L[ch] = g * c[ch];
                std::copy_n(&k.rgba[(r * m + x) * 4], 4, c);
                over_px(L, nullptr, nullptr, c, nullptr, nullptr, nullptr, gs.blend);
                if (!W) continue;
                const float keep = 1.0f - L[3];
                w[x] = g * w[x] + keep * k.w[r * m + x];
                for (int ch = 0; ch < 2; ++ch) {
                    F[(o + x) * 2 + ch] = g * F[(o + x) * 2 + ch] + keep * k.fwd[(r * m + x) * 2 + ch];
                    B[(o + x) * 2 + ch] = g * B[(o + x) * 2 + ch] + keep * k.bwd[(r * m + x) * 2 + ch];
                }
            }
        }
    }

    // Positions of every mesh of every layer at time t / pose.
    using Positions = std::vector<std::vector<std::vector<glm::dvec2>>>;
    void positions_at(const Pose& pose, Positions& out, bool include_static = false) const {
        const std::vector<glm::dmat3> m = bone_skinning_matrices(rig, pose);
        out.resize(layers.size());
        for (std::size_t l = 0; l < layers.size(); ++l) {
            if (layers[l].is_static && !include_static) { out[l].clear(); continue; }
            out[l].resize(layers[l].meshes.size());
            for (std::size_t k = 0; k < layers[l].meshes.size(); ++k) {
                skin_vertices(layers[l].meshes[k], m, out[l][k]);
                if (sx != 1 || sy != 1 || overscan != 0) {  // onto the frame (a proxy render, overscan)
                    const auto o = static_cast<double>(overscan);
                    for (glm::dvec2& p : out[l][k]) p = {p.x * sx + o, p.y * sy + o};
                }
            }
        }
    }
    Pose pose_at(const Motion& motion, double t) const {
        return motion.evaluate(t, rig.bones.size(), rig.nodes.size());
    }

    // f(x0, x1, y0, y1) for the pixel box (inclusive, clipped to the canvas; maybe empty) of each
    // outline edge of the layer.
    template <class F>
    void for_outline_boxes(const LayerData& ld, const std::vector<std::vector<glm::dvec2>>& pos, F&& f) const {
        constexpr double kMargin = 1.0 / 128;
        for (std::size_t k = 0; k < ld.meshes.size(); ++k) {
            const CardMesh& mesh = ld.meshes[k];
            const auto& p = pos[k];
            const std::vector<std::uint8_t>& outline = ld.outlines[k];
            for (std::size_t ti = 0; ti < mesh.triangles.size(); ++ti) {
                if (!outline[ti]) continue;
                for (int e = 0; e < 3; ++e) {
                    if (!((outline[ti] >> e) & 1u)) continue;
                    const glm::dvec2 a = p[static_cast<std::size_t>(mesh.triangles[ti][static_cast<std::size_t>(e)])];
                    const glm::dvec2 b = p[static_cast<std::size_t>(mesh.triangles[ti][static_cast<std::size_t>((e + 1) % 3)])];
                    const double lo_x = clamp_coord(std::min(a.x, b.x)) - kMargin, hi_x = clamp_coord(std::max(a.x, b.x)) + kMargin;
                    const double lo_y = clamp_coord(std::min(a.y, b.y)) - kMargin, hi_y = clamp_coord(std::max(a.y, b.y)) + kMargin;
                    f(std::max(0, static_cast<int>(std::floor(lo_x))), std::min(width - 1, static_cast<int>(std::floor(hi_x))),
                      std::max(0, static_cast<int>(std::floor(lo_y))), std::min(height - 1, static_cast<int>(std::floor(hi_y))));
                }
            }
        }
    }
    // Flags (with the draw's stamp) the pixels an outline edge (mesh border, tear) may cross:
    // the box of its end points, widened past the 1/256 px snapping. There the coverage is
    // sampled (anti-aliased), elsewhere the pixel centre decides. Marked for the whole layer
    // before any triangle is drawn, so every triangle sharing a pixel uses the same rule.
    void mark_outlines(const LayerData& ld, const std::vector<std::vector<glm::dvec2>>& pos, EdgeFlags& edge) const {
        for_outline_boxes(ld, pos, [&](int x0, int x1, int y0, int y1) {
            for (int y = y0; y <= y1; ++y)
                if (x0 <= x1) std::fill_n(&edge.map[static_cast<std::size_t>(y) * width + x0], x1 - x0 + 1, edge.stamp);
        });
    }

    // f(setup, vector planes or nullptr) for each triangle of layer l that draws something, in
    // mesh and triangle order (the order of the sums per pixel).
    template <class F>
    void for_each_setup(std::size_t l, const std::vector<std::vector<glm::dvec2>>& pos,
                        const std::vector<std::vector<float>>* mv, F&& f) const {
        const LayerData& ld = layers[l];
        for (std::size_t k = 0; k < ld.meshes.size(); ++k) {
            const CardMesh& mesh = ld.meshes[k];
            const auto& p = pos[k];
            for (std::size_t ti = 0; ti < mesh.triangles.size(); ++ti) {
                const auto& t = mesh.triangles[ti];
                TriangleIn tri;
                for (int c = 0; c < 3; ++c) {
                    tri.p[c] = p[t[c]];
                    tri.X[c] = snap(tri.p[c].x);
                    tri.Y[c] = snap(tri.p[c].y);
                    tri.st[c] = ld.texels[k][static_cast<std::size_t>(t[c])];
                    tri.mv[c] = mv ? &(*mv)[k][static_cast<std::size_t>(t[c]) * 4] : nullptr;
                }
                Setup st;
                Affine M[4];
                if (setup_triangle(tri, ld.tex, width, height, st, mv ? M : nullptr)) f(st, mv ? M : nullptr);
            }
        }
    }

    // Layer l into a canvas-wide (or, at create(), its own box's) accumulator.
    void draw_layer(std::size_t l, const std::vector<std::vector<glm::dvec2>>& pos,
                    const std::vector<std::vector<float>>* mv, Accum& acc) const {
        const LayerData& ld = layers[l];
        EdgeFlags& edge = new_edge_flags();
        mark_outlines(ld, pos, edge);
        const Target tg = target_of(acc);
        for_each_setup(l, pos, acc.fwd.empty() ? nullptr : mv, [&](const Setup& st, const Affine* M) {
            const int px0 = std::max(st.px0, acc.x0), px1 = std::min(st.px1, acc.x0 + acc.w);
            const int py0 = std::max(st.py0, acc.y0), py1 = std::min(st.py1, acc.y0 + acc.h);
            if (px0 >= px1 || py0 >= py1) return;
            acc.mark(px0, px1, py0, py1);
            raster(st, M, ld.tex, tg, edge, width);
        });
    }

    // A layer's sums over one screen tile (kBinW x kBinH px), zero between uses.
    struct TileSums {
        std::vector<float> rgba = std::vector<float>(kBinW * kBinH * 4, 0.0f), cov = std::vector<float>(kBinW * kBinH, 0.0f);
        std::vector<float> fwd = std::vector<float>(kBinW * kBinH * 2, 0.0f), bwd = std::vector<float>(kBinW * kBinH * 2, 0.0f);
    };
    // One moving layer of a frame, ready to be drawn band by band (kBinH rows): its vertices
    // snapped once; its triangles, and its outline edges' flag boxes (mark_outlines()), sorted
    // (counting sort, keeping the mesh order) by the bands they overlap.
    struct Binned {
        Box box;                               // pixel box of its meshes (empty: draws nothing)
        std::vector<std::vector<std::int64_t>> X, Y;  // per mesh, per vertex: snap(position)
        struct Ref { int mesh, tri; };
        std::vector<int> start;                // band b holds refs[start[b] .. start[b + 1])
        std::vector<Ref> refs;
        std::vector<int> outline_start;        // band b holds outlines[outline_start[b] ..]
        std::vector<std::array<int, 4>> outlines;  // x0, x1, y0, y1 (inclusive)
    };
    void bin_layer(std::size_t l, const std::vector<std::vector<glm::dvec2>>& pos, Binned& out) const {
        const LayerData& ld = layers[l];
        out.X.resize(pos.size());
        out.Y.resize(pos.size());
        const auto bh = static_cast<std::size_t>((height + kBinH - 1) / kBinH);
        out.start.assign(bh + 1, 0);
        out.refs.clear();
        out.outline_start.assign(bh + 1, 0);
        out.outlines.clear();
        // The union of its meshes' boxes, as for a still layer (a mesh wholly off the canvas adds
        // nothing); the snapped vertices kept for the setups.
        out.box = {};
        for (std::size_t k = 0; k < pos.size(); ++k) out.box.add(mesh_box(pos[k], width, height, &out.X[k], &out.Y[k]));
        if (out.box.empty()) return;
        // The bands a triangle's pixel box covers (its rows as setup_triangle()), found once:
        // bin_sort walks them twice.
        struct Span { Binned::Ref ref; int b0, b1; };
        thread_local std::vector<Span> spans;
        spans.clear();
        for (std::size_t k = 0; k < ld.meshes.size(); ++k) {
            const std::vector<std::int64_t>& Y = out.Y[k];
            const auto& tris = ld.meshes[k].triangles;
            for (std::size_t ti = 0; ti < tris.size(); ++ti) {
                const std::int64_t a = Y[static_cast<std::size_t>(tris[ti][0])], b = Y[static_cast<std::size_t>(tris[ti][1])],
                                   c = Y[static_cast<std::size_t>(tris[ti][2])];
                int r0, r1;
                pixel_span(std::min({a, b, c}), std::max({a, b, c}), height, r0, r1);
                if (r0 < r1) spans.push_back({{static_cast<int>(k), static_cast<int>(ti)}, r0 / kBinH, (r1 - 1) / kBinH});
            }
        }
        bin_sort(bh, [&](auto&& put) {
            for (const Span& sp : spans)
                for (int b = sp.b0; b <= sp.b1; ++b) put(b, sp.ref);
        }, out.start, out.refs);
        // Outline flags are marked band by band into a band-sized map (band_flags()): the same
        // flags over the band as one canvas-wide map marked for the whole layer.
        thread_local std::vector<std::array<int, 4>> boxes;  // found once: bin_sort walks them twice
        boxes.clear();
        for_outline_boxes(ld, pos, [&](int x0, int x1, int y0, int y1) {
            if (x0 <= x1 && y0 <= y1) boxes.push_back({x0, x1, y0, y1});
        });
        bin_sort(bh, [&](auto&& put) {
            for (const auto& bx : boxes)
                for (int b = bx[2] / kBinH; b <= bx[3] / kBinH; ++b) put(b, bx);
        }, out.outline_start, out.outlines);
    }
    // The outline flags of band `band` (rows y0 .. y0 + kBinH) of a binned layer, in `flags` with
    // a fresh stamp.
    void band_flags(const Binned& bl, int band, EdgeFlags& flags) const {
        next_stamp(flags, static_cast<std::size_t>(width) * kBinH);
        const int y0 = band * kBinH, y1 = std::min(height, y0 + kBinH);
        flags.y0 = y0;
        for (int i = bl.outline_start[static_cast<std::size_t>(band)]; i < bl.outline_start[static_cast<std::size_t>(band) + 1]; ++i) {
            const auto& b = bl.outlines[static_cast<std::size_t>(i)];
            for (int y = std::max(b[2], y0); y <= std::min(b[3], y1 - 1); ++y)
                std::fill_n(&flags.map[static_cast<std::size_t>(y - y0) * width + b[0]], b[1] - b[0] + 1, flags.stamp);
        }
    }

    // One band of a binned layer, ready to draw: its triangles set up (a triangle over two bands
    // is set up in each) and sorted, keeping their order, by the kBinW px tiles they overlap.
    struct BandSetups {
        std::vector<Setup> setups;
        std::vector<std::array<Affine, 4>> planes;  // per setup, with vectors
        // Per setup: 0 alone, 1 drawn with the next as a pair (raster_pair()), 2 that next.
        std::vector<std::uint8_t> pair;
        std::vector<int> start, tri;                // tile bx holds tri[start[bx] .. start[bx + 1]) (not a pair's second)
    };
    void setup_band(std::size_t l, const std::vector<std::vector<glm::dvec2>>& pos,
                    const std::vector<std::vector<float>>* mv, const Binned& bl, int band, BandSetups& out) const {
        const LayerData& ld = layers[l];
        const int bw = (width + kBinW - 1) / kBinW;
        out.setups.clear();
        out.planes.clear();
        out.pair.clear();
        Binned::Ref last{-1, -1};  // the triangle of the last setup kept
        for (int i = bl.start[static_cast<std::size_t>(band)]; i < bl.start[static_cast<std::size_t>(band) + 1]; ++i) {
            const Binned::Ref r = bl.refs[static_cast<std::size_t>(i)];
            const auto k = static_cast<std::size_t>(r.mesh);
            const CardMesh& mesh = ld.meshes[k];
            const auto& t = mesh.triangles[static_cast<std::size_t>(r.tri)];
            TriangleIn tri;
            for (int c = 0; c < 3; ++c) {
                const auto v = static_cast<std::size_t>(t[static_cast<std::size_t>(c)]);
                tri.p[c] = pos[k][v];
                tri.X[c] = bl.X[k][v];
                tri.Y[c] = bl.Y[k][v];
                tri.st[c] = ld.texels[k][v];
                tri.mv[c] = mv ? &(*mv)[k][v * 4] : nullptr;
            }
            // Set up in place: dropped again when it draws nothing.
            Setup& st = out.setups.emplace_back();
            Affine* M = mv ? out.planes.emplace_back().data() : nullptr;
            if (!setup_triangle(tri, ld.tex, width, height, st, M)) {
                out.setups.pop_back();
                if (mv) out.planes.pop_back();
                continue;
            }
            // The second half of a pair when the last setup kept is its mesh predecessor.
            const bool second = last.mesh == r.mesh && last.tri + 1 == r.tri && out.pair.back() == 0 &&
                                ld.shares_next[k][static_cast<std::size_t>(last.tri)];
            if (second) out.pair.back() = 1;
            out.pair.push_back(second ? 2 : 0);
            last = r;
        }
        bin_sort(static_cast<std::size_t>(bw), [&](auto&& put) {
            for (std::size_t i = 0; i < out.setups.size(); ++i) {
                if (out.pair[i] == 2) continue;
                const int x0 = out.pair[i] == 1 ? std::min(out.setups[i].px0, out.setups[i + 1].px0) : out.setups[i].px0;
                const int x1 = out.pair[i] == 1 ? std::max(out.setups[i].px1, out.setups[i + 1].px1) : out.setups[i].px1;
                for (int bx = x0 / kBinW; bx <= (x1 - 1) / kBinW; ++bx) put(bx, static_cast<int>(i));
            }
        }, out.start, out.tri);
    }

    // A screen tile: [x0, x1) x [y0, y1) on the canvas, pixel (x, y) at at(x, y) of its buffers.
    struct Tile {
        int x0, y0, x1, y1;
        [[nodiscard]] std::size_t at(int x, int y) const { return static_cast<std::size_t>(y - y0) * kBinW + (x - x0); }
    };
    // Draws tile bx of a set-up band into `sums`; returns the part its triangles' boxes touch
    // (clipped to the tile; empty when none did): all that can hold data.
    Box draw_bin(std::size_t l, const BandSetups& bs, const EdgeFlags& edge, int bx, const Tile& tile, bool with_cov,
                 bool with_mv, TileSums& sums) const {
        Box u{tile.x1, tile.y1, tile.x0, tile.y0};
        const int i0 = bs.start[static_cast<std::size_t>(bx)], i1 = bs.start[static_cast<std::size_t>(bx) + 1];
        if (i0 == i1) return {};
        const Target tg{sums.rgba.data(), with_cov ? sums.cov.data() : nullptr, with_mv ? sums.fwd.data() : nullptr,
                        with_mv ? sums.bwd.data() : nullptr, tile.x0, tile.y0, kBinW, kBinH};
        auto add = [&](const Setup& st) {
            u.x0 = std::min(u.x0, st.px0); u.x1 = std::max(u.x1, st.px1);
            u.y0 = std::min(u.y0, st.py0); u.y1 = std::max(u.y1, st.py1);
        };
        for (int i = i0; i < i1; ++i) {
            const auto k = static_cast<std::size_t>(bs.tri[static_cast<std::size_t>(i)]);
            const Setup& st = bs.setups[k];
            add(st);
            if (bs.pair[k] == 1) {
                add(bs.setups[k + 1]);
                raster_pair(st, bs.setups[k + 1], with_mv ? bs.planes[k].data() : nullptr,
                            with_mv ? bs.planes[k + 1].data() : nullptr, layers[l].tex, tg, edge, width);
            } else {
                raster(st, with_mv ? bs.planes[k].data() : nullptr, layers[l].tex, tg, edge, width);
            }
        }
        u.x0 = std::max(u.x0, tile.x0); u.x1 = std::min(u.x1, tile.x1);
        u.y0 = std::max(u.y0, tile.y0); u.y1 = std::min(u.y1, tile.y1);
        return u.empty() ? Box{} : u;
    }

    // Sizes a map for n pixels and takes the next stamp for a draw: flags of earlier draws hold
    // other values, so nothing is cleared between draws (the map is cleared when the stamp wraps).
    static void next_stamp(EdgeFlags& f, std::size_t n) {
        if (f.map.size() < n) f.map.assign(n, 0);
        if (++f.stamp == 0) {
            std::fill(f.map.begin(), f.map.end(), std::uint8_t{0});
            f.stamp = 1;
        }
    }
    // Per thread, the canvas-wide outline flags of the next draw_layer().
    EdgeFlags& new_edge_flags() const {
        thread_local EdgeFlags f;
        next_stamp(f, static_cast<std::size_t>(width) * height);
        return f;
    }

    void render_tiled(const Positions& centre, const std::vector<std::vector<std::vector<float>>>& mv, bool want_mv,
                      FrameImage& out) const;
    // A motion-blurred frame: the mean of whole frames at the sub-frame samples `subs`.
    // subs[at_t] (at_t >= 0) is at t: its frame is drawn once, with the vectors.
    void render_blurred(const Positions& centre, const std::vector<Positions>& subs, int at_t,
                        const std::vector<std::vector<std::vector<float>>>& mv, bool want_mv, FrameImage& out) const;
    void render(const Motion* motion, const Pose* pose, double t, FrameImage& out) const;
    // out's size, its composite's, and one LayerFrame a layer (with its blend) when they are made.
    void start_frame(FrameImage& out) const;
    // The IdMatteLayer list and groups of a frame's layer images (id_mattes()).
    std::vector<IdMatteLayer> id_layers(const FrameImage& f) const;
    std::vector<IdMatteGroup> id_groups() const;
    // The ID mattes of a sharp frame (with opt.id_matte_ranks), from its layer images.
    void id_pass(FrameImage& out) const;
};

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;
Renderer::~Renderer() = default;
std::size_t Renderer::frame_bytes() const {
    const Impl& im = *impl_;
    const auto npx = static_cast<std::size_t>(im.width) * static_cast<std::size_t>(im.height);
    const bool mv = im.opt.motion_vectors;
    // Composite RGBA and its forward, backward vectors (4 floats each).
    std::size_t bytes = npx * 16 + (mv ? npx * 16 : 0);
    std::size_t part_px = 0, part_bytes = 0;  // the layer parts' pixels and bytes
    if (im.opt.layer_images)
        for (const Impl::LayerData& ld : im.layers) {
            // A part covers the layer's box that frame: a moving layer's rest box, grown by an
            // eighth of the frame on each side for its sway (clipped to the frame).
            Box b = ld.is_static ? box_of(ld.still) : ld.rest_box;
            if (!ld.is_static && !b.empty()) {
                const int gx = im.width / 8, gy = im.height / 8;
                b = intersect({b.x0 - gx, b.y0 - gy, b.x1 + gx, b.y1 + gy}, {0, 0, im.width, im.height});
            }
            if (b.empty()) continue;
            const std::size_t n = static_cast<std::size_t>(b.x1 - b.x0) * static_cast<std::size_t>(b.y1 - b.y0);
            part_px += n;
            part_bytes += n * (mv ? 32 : 16);
        }
    bytes += part_bytes;
    // Motion blur (render_blurred()): one sharp frame at a time, with its layer parts, beside the
    // sums, and each layer's summed ID shares.
    if (im.opt.shutter_angle_deg > 0 && im.opt.blur_samples > 1) {
        bytes += npx * 16 + (mv ? npx * 16 : 0) + part_bytes;
        if (im.opt.id_matte_ranks > 0) bytes += part_px * 4;
    }
    bytes += npx * static_cast<std::size_t>(im.opt.id_matte_ranks) * 8;  // the ID mattes' (id, share) pairs
    return bytes;
}

int Renderer::width() const { return impl_->width; }
int Renderer::height() const { return impl_->height; }
int Renderer::overscan() const { return impl_->overscan; }
const RenderOptions& Renderer::options() const { return impl_->opt; }

Result<Renderer> Renderer::create(const RigData& rig, const LayerStack& stack, const CardSet& cards,
                                  const RenderOptions& options) {
    if (stack.canvas_width <= 0 || stack.canvas_height <= 0)
        return Error{"", "layer stack", "the canvas is empty (" + std::to_string(stack.canvas_width) + "x" +
                                            std::to_string(stack.canvas_height) + ")"};
    if (!(options.fps > 0)) return Error{"", "render options", "fps must be positive"};
    if (options.shutter_angle_deg < 0 || options.shutter_angle_deg > 360)
        return Error{"", "render options", "the shutter angle must be within 0..360 degrees"};
    if (!(options.shutter_offset >= -1 && options.shutter_offset <= 1))
        return Error{"", "render options", "the shutter offset must be within -1..1"};
    if (rig.bone_order.size() != rig.bones.size() || rig.root_of_node.size() != rig.nodes.size())
        return Error{"", "rig", "the rig's topology is not built (build_topology)"};
    if (!(options.scale > 0 && options.scale <= 4))
        return Error{"", "render options", "the scale must be above 0 and at most 4"};
    if (options.overscan < 0 || options.overscan > 4096)
        return Error{"", "render options", "the overscan must be 0 to 4096 px"};
    if (options.id_matte_ranks < 0 || options.id_matte_ranks > 16)
        return Error{"", "render options", "ID mattes take 0 to 16 ranks"};
    if (options.id_matte_ranks > 0 && options.layer_ids.size() != stack.layers.size())
        return Error{"", "render options", "ID mattes need one id a layer (" + std::to_string(options.layer_ids.size()) +
                                               " for " + std::to_string(stack.layers.size()) + ")"};
    auto impl = std::make_unique<Impl>();
    impl->rig = rig;
    impl->opt = options;
    impl->opt.blur_samples = std::max(1, options.blur_samples);
    if (options.id_matte_ranks > 0) impl->opt.layer_images = true;  // the shares come from them
    // The canvas's part of the frame, then the overscan around it (a whole number of frame px,
    // so the canvas is drawn exactly as without it).
    const int cw = std::max(1, static_cast<int>(std::lround(stack.canvas_width * options.scale)));
    const int ch = std::max(1, static_cast<int>(std::lround(stack.canvas_height * options.scale)));
    impl->sx = static_cast<double>(cw) / stack.canvas_width;
    impl->sy = static_cast<double>(ch) / stack.canvas_height;
    impl->overscan = static_cast<int>(std::lround(options.overscan * options.scale));
    impl->width = cw + 2 * impl->overscan;
    impl->height = ch + 2 * impl->overscan;

    std::vector<std::vector<const CardMesh*>> by_layer(stack.layers.size());
    for (std::size_t m = 0; m < cards.meshes.size(); ++m) {
        const CardMesh& mesh = cards.meshes[m];
        const std::string where = "card mesh " + std::to_string(m);
        if (mesh.layer < 0 || mesh.layer >= static_cast<int>(stack.layers.size()))
            return Error{"", where, "refers to layer " + std::to_string(mesh.layer) + ", but the stack has " +
                                        count(static_cast<long>(stack.layers.size()), "layer", "layers")};
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
            for (int c : mesh.triangles[t])
                if (c < 0 || c >= static_cast<int>(mesh.vertices.size()))
                    return Error{"", where + " (layer '" + stack.layers[mesh.layer].name + "')",
                                 "triangle " + std::to_string(t) + " names vertex " + std::to_string(c) +
                                     ", which does not exist"};
        for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
            const CardVertex& cv = mesh.vertices[v];
            if (!std::isfinite(cv.rest.x) || !std::isfinite(cv.rest.y) || !std::isfinite(cv.uv.x) ||
                !std::isfinite(cv.uv.y))
                return Error{"", where + " (layer '" + stack.layers[mesh.layer].name + "')",
                             "vertex " + std::to_string(v) + " has a non-finite position or uv"};
        }
        by_layer[mesh.layer].push_back(&mesh);
    }
    for (std::size_t l = 0; l < stack.layers.size(); ++l) {
        const Layer& layer = stack.layers[l];
        if (!layer.visible) continue;
        const ImageRGBA& im = layer.image;
        if (im.width <= 0 || im.height <= 0) continue;
        if (im.pixels.size() != static_cast<std::size_t>(im.width) * im.height * 4)
            return Error{"", "layer '" + layer.name + "'", "its pixel buffer does not match its size"};
        Impl::LayerData ld;
        ld.layer = static_cast<int>(l);
        ld.name = layer.name;
        ld.opacity = opacity_in_groups(stack, l);
        ld.fade = ld.opacity > 0 ? layer.opacity / ld.opacity : 0.0f;
        ld.blend = layer.blend;
        for (const CardMesh* m : by_layer[l]) ld.meshes.push_back(*m);
        if (ld.meshes.empty()) {
            // No card: the layer's rectangle, at rest.
            CardMesh quad;
            quad.layer = static_cast<int>(l);
            const double x0 = layer.x, y0 = layer.y, x1 = layer.x + im.width, y1 = layer.y + im.height;
            const glm::dvec2 corners[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
            const glm::dvec2 uvs[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
            for (int c = 0; c < 4; ++c) {
                CardVertex v;
                v.rest = corners[c];
                v.uv = uvs[c];
                v.bones = {-1, -1, -1, -1};
                v.weights = {0, 0, 0, 0};
                quad.vertices.push_back(v);
            }
            quad.triangles = {{0, 1, 2}, {0, 2, 3}};
            ld.meshes.push_back(std::move(quad));
        }
        for (const CardMesh& m : ld.meshes) {
            ld.outlines.push_back(outline_edges(m));
            drop_clear_outlines(m, im, ld.outlines.back());
            ld.texels.push_back(texel_coords(m, im));
            ld.shares_next.push_back(shares_next_edge(m));
        }
        ld.tex = build_mips(im);
        ld.is_static = true;
        for (const CardMesh& m : ld.meshes)
            for (const CardVertex& v : m.vertices)
                for (int k = 0; k < kMaxInfluences; ++k)
                    if (v.weights[k] != 0 && v.bones[k] >= 0 && v.bones[k] < static_cast<int>(rig.bones.size()))
                        ld.is_static = false;
        impl->layers.push_back(std::move(ld));
    }
    for (const LayerGroup& g : stack.groups) {
        int first = -1, last = -1;
        for (std::size_t l = 0; l < impl->layers.size(); ++l)
            if (impl->layers[l].layer >= g.first && impl->layers[l].layer <= g.last) {
                if (first < 0) first = static_cast<int>(l);
                last = static_cast<int>(l);
            }
        if (first >= 0) impl->groups.push_back({first, last, g.opacity, g.isolated, g.blend});
    }
    std::stable_sort(impl->groups.begin(), impl->groups.end(), [](const Impl::GroupSpan& a, const Impl::GroupSpan& b) {
        return a.first != b.first ? a.first < b.first : a.last > b.last;
    });
    // Static layers: rasterise once at rest.
    {
        Impl::Positions rest;
        impl->positions_at(Pose::rest(rig), rest, true);
        for (std::size_t l = 0; l < impl->layers.size(); ++l) {
            Impl::LayerData& ld = impl->layers[l];
            Box box;
            for (const auto& p : rest[l]) box.add(mesh_box(p, impl->width, impl->height));
            ld.rest_box = box;
            if (!ld.is_static) continue;
            ld.still.reset(box.x0, box.y0, box.x1 - box.x0, box.y1 - box.y0, false);
            if (!box.empty()) {
                impl->draw_layer(l, rest[l], nullptr, ld.still);
                finalise(ld.still, ld.opacity);
            }
            ld.tex = Texture{};  // frames composite it from `still` and never sample it again
        }
    }
    return Renderer(std::move(impl));
}

namespace {
// n floats of a layer's image, times its groups' fade k (a plain copy when there is none).
inline void copy_faded(const float* src, std::size_t n, float k, float* dst) {
    if (k == 1.0f) std::copy_n(src, n, dst);
    else for (std::size_t c = 0; c < n; ++c) dst[c] = k * src[c];
}

// The layer over its box lb (the EXR part's data window), from its accumulator: its drawn
// tiles, zero elsewhere (each pixel written once). Vectors zero where the layer has none (a
// still layer) but the frame has them.
void accum_layer_image(int layer, const std::string& name, const Accum& acc, const Box& lb, bool src_mv,
                       bool want_mv, float fade, LayerFrame& lf) {
    const Accum* src = &acc;
    lf.layer = layer;
    lf.name = name;
    lf.x = lb.x0;
    lf.y = lb.y0;
    lf.image.width = std::max(0, lb.x1 - lb.x0);
    lf.image.height = std::max(0, lb.y1 - lb.y0);
    const auto n = static_cast<std::size_t>(lf.image.width) * lf.image.height;
    lf.image.pixels.resize(n * 4);
    if (src_mv) { lf.forward.resize(n * 2); lf.backward.resize(n * 2); }
    else if (want_mv) { lf.forward.assign(n * 2, 0.0f); lf.backward.assign(n * 2, 0.0f); }
    else { lf.forward.clear(); lf.backward.clear(); }
    // lb lies inside src's box; walk each row tile column by tile column of src.
    for (int y = lb.y0; y < lb.y1; ++y) {
        const int sy = y - src->y0;
        for (int x = lb.x0; x < lb.x1;) {
            const int sx = x - src->x0, tx = sx / kTile;
            const int xe = std::min(lb.x1, src->x0 + (tx + 1) * kTile);
            const std::size_t si = static_cast<std::size_t>(sy) * src->w + sx;
            const std::size_t di = static_cast<std::size_t>(y - lb.y0) * lf.image.width + (x - lb.x0);
            const auto m = static_cast<std::size_t>(xe - x);
            if (src->dirty[static_cast<std::size_t>((sy / kTile) * src->tw + tx)]) {
                copy_faded(&src->rgba[si * 4], m * 4, fade, &lf.image.pixels[di * 4]);
                if (src_mv) {
                    std::copy_n(&src->fwd[si * 2], m * 2, &lf.forward[di * 2]);
                    std::copy_n(&src->bwd[si * 2], m * 2, &lf.backward[di * 2]);
                }
            } else {
                std::fill_n(&lf.image.pixels[di * 4], m * 4, 0.0f);
                if (src_mv) {
                    std::fill_n(&lf.forward[di * 2], m * 2, 0.0f);
                    std::fill_n(&lf.backward[di * 2], m * 2, 0.0f);
                }
            }
            x = xe;
        }
    }
}
}  // namespace

void Renderer::Impl::render(const Motion* motion, const Pose* pose, double t, FrameImage& out) const {
    const bool want_mv = opt.motion_vectors && motion != nullptr;
    const bool blur = motion != nullptr && opt.shutter_angle_deg > 0 && opt.blur_samples > 1;
    const double frame_dt = 1.0 / opt.fps;

    // Sub-frame times over the shutter, centred on t (and moved by the offset's half shutters):
    // t_s = t + ((s + 0.5) / S - 1/2 + offset / 2) shutter. The bracket is summed first, so with
    // an odd S and no offset the middle sample is t itself, whose frame also gives the vectors.
    std::vector<double> times;
    int sample_at_t = -1;
    if (blur) {
        const double shutter = opt.shutter_angle_deg / 360.0 * frame_dt;
        for (int s = 0; s < opt.blur_samples; ++s) {
            times.push_back(t + ((s + 0.5) / opt.blur_samples - 0.5 + 0.5 * opt.shutter_offset) * shutter);
            if (times.back() == t) sample_at_t = s;
        }
    }
    Positions centre;
    positions_at(pose ? *pose : pose_at(*motion, t), centre);
    std::vector<Positions> subs(times.size());
    for (std::size_t s = 0; s < times.size(); ++s) positions_at(pose_at(*motion, times[s]), subs[s]);

    // Per-vertex motion vectors (fx, fy, bx, by), px/frame.
    std::vector<std::vector<std::vector<float>>> mv(layers.size());
    if (want_mv) {
        Positions next, prev;
        positions_at(pose_at(*motion, t + frame_dt), next);
        positions_at(pose_at(*motion, t - frame_dt), prev);
        for (std::size_t l = 0; l < layers.size(); ++l) {
            mv[l].resize(centre[l].size());
            for (std::size_t k = 0; k < centre[l].size(); ++k) {
                auto& dst = mv[l][k];
                dst.resize(centre[l][k].size() * 4);
                for (std::size_t v = 0; v < centre[l][k].size(); ++v) {
                    const glm::dvec2 f = next[l][k][v] - centre[l][k][v];
                    const glm::dvec2 b = prev[l][k][v] - centre[l][k][v];
                    dst[v * 4 + 0] = static_cast<float>(f.x);
                    dst[v * 4 + 1] = static_cast<float>(f.y);
                    dst[v * 4 + 2] = static_cast<float>(b.x);
                    dst[v * 4 + 3] = static_cast<float>(b.y);
                }
            }
        }
    }

    if (blur) {
        render_blurred(centre, subs, sample_at_t, mv, want_mv, out);
        return;
    }
    start_frame(out);
    render_tiled(centre, mv, want_mv, out);
    id_pass(out);
}

void Renderer::Impl::start_frame(FrameImage& out) const {
    out.width = width;
    out.height = height;
    out.overscan = overscan;
    out.composite.width = width;
    out.composite.height = height;
    out.layers.resize(opt.layer_images ? layers.size() : 0);
    for (std::size_t l = 0; l < out.layers.size(); ++l) out.layers[l].blend = layers[l].blend;
}

// Motion blur: the frame is the mean of the whole frames at the shutter's sub-frame samples,
// each made as a sharp one (render_tiled()), so a layer hidden under another that moves with it
// stays hidden through the blur (blurring each layer and compositing the means would let it show
// through the blurred edge of the one above). A layer part is the mean of its samples' parts over
// the union of their boxes, and the ID mattes the mean of their shares, so they still sum to the
// composite's alpha. The vectors are those of the sharp frame at t (the shutter's centre), as a
// retime or a vector blur in comp wants them.
void Renderer::Impl::render_blurred(const Positions& centre, const std::vector<Positions>& subs, int at_t,
                                    const std::vector<std::vector<std::vector<float>>>& mv, bool want_mv,
                                    FrameImage& out) const {
    start_frame(out);
    const auto npx = static_cast<std::size_t>(width) * height;
    out.composite.pixels.assign(npx * 4, 0.0f);
    // Each layer part's box: the union of the boxes it has at the samples (and at t, whose frame
    // gives the vectors), as render_tiled() boxes a frame's layer.
    std::vector<Box> boxes(layers.size());
    for (std::size_t l = 0; l < layers.size(); ++l) {
        if (layers[l].is_static) { boxes[l] = box_of(layers[l].still); continue; }
        auto add = [&](const Positions& p) { for (const auto& m : p[l]) boxes[l].add(mesh_box(m, width, height)); };
        for (const Positions& sp : subs) add(sp);
        if (want_mv) add(centre);
    }
    for (std::size_t l = 0; l < out.layers.size(); ++l) {
        LayerFrame& lf = out.layers[l];
        lf.layer = layers[l].layer;
        lf.name = layers[l].name;
        const Box& b = boxes[l];
        lf.x = b.empty() ? 0 : b.x0;
        lf.y = b.empty() ? 0 : b.y0;
        lf.image.width = b.empty() ? 0 : b.x1 - b.x0;
        lf.image.height = b.empty() ? 0 : b.y1 - b.y0;
        const auto n = static_cast<std::size_t>(lf.image.width) * lf.image.height;
        lf.image.pixels.assign(n * 4, 0.0f);
        if (want_mv) { lf.forward.assign(n * 2, 0.0f); lf.backward.assign(n * 2, 0.0f); }
        else { lf.forward.clear(); lf.backward.clear(); }
    }
    const bool ids = opt.id_matte_ranks > 0;
    IdShareSums shares;
    if (ids) shares.reset(id_layers(out));  // over the layer parts' union boxes
    const std::vector<IdMatteGroup> groups_of_ids = ids ? id_groups() : std::vector<IdMatteGroup>{};
    // f's layer part l added into the part over its union box: dst += w * src (vectors: copied).
    auto add_part = [&](const LayerFrame& src, LayerFrame& dst, float w, bool vectors) {
        for (int y = 0; y < src.image.height; ++y) {
            const std::size_t si = static_cast<std::size_t>(y) * src.image.width;
            const std::size_t di = static_cast<std::size_t>(y + src.y - dst.y) * dst.image.width + (src.x - dst.x);
            const auto n = static_cast<std::size_t>(src.image.width);
            if (vectors) {
                std::copy_n(&src.forward[si * 2], n * 2, &dst.forward[di * 2]);
                std::copy_n(&src.backward[si * 2], n * 2, &dst.backward[di * 2]);
                continue;
            }
            const float* a = &src.image.pixels[si * 4];
            float* d = &dst.image.pixels[di * 4];
            for (std::size_t k = 0; k < n * 4; ++k) d[k] += w * a[k];
        }
    };
    thread_local FrameImage sample;
    // The sharp frame at t's vectors, and its layer parts' (a frame drawn with vectors has the
    // same colours as one drawn without).
    auto take_vectors = [&] {
        out.forward.swap(sample.forward);
        out.backward.swap(sample.backward);
        for (std::size_t l = 0; l < out.layers.size(); ++l)
            if (!sample.layers[l].forward.empty()) add_part(sample.layers[l], out.layers[l], 0.0f, true);
    };
    const float w = 1.0f / static_cast<float>(subs.size());
    for (std::size_t s = 0; s < subs.size(); ++s) {
        const bool vectors_here = want_mv && static_cast<int>(s) == at_t;
        start_frame(sample);
        render_tiled(subs[s], mv, vectors_here, sample);
        const float* c = sample.composite.pixels.data();
        float* d = out.composite.pixels.data();
        for (std::size_t k = 0; k < npx * 4; ++k) d[k] += w * c[k];
        for (std::size_t l = 0; l < out.layers.size(); ++l) add_part(sample.layers[l], out.layers[l], w, false);
        if (ids) add_id_shares(width, height, id_layers(sample), groups_of_ids, w, shares);
        if (vectors_here) take_vectors();
    }
    if (want_mv && at_t < 0) {
        start_frame(sample);
        render_tiled(centre, mv, true, sample);
        take_vectors();
    } else if (!want_mv) {
        out.forward.clear();
        out.backward.clear();
    }
    if (ids) rank_id_shares(width, height, id_layers(out), shares, opt.id_matte_ranks, out.id_matte);
    else out.id_matte.clear();
}

// A frame without motion blur, band by band (kBinH rows, in cache while every layer draws into
// it, bottom to top; a moving layer tile by tile of kBinW px). Per pixel these are the same
// operations in the same order as a canvas accumulator's (draw_layer(): the layer's triangles in
// mesh order, then finalise, then "over"), as a still layer is drawn at create(), so a layer
// gives the same bytes moving or still at the same place.
void Renderer::Impl::render_tiled(const Positions& centre, const std::vector<std::vector<std::vector<float>>>& mv,
                                  bool want_mv, FrameImage& out) const {
    const auto npx = static_cast<std::size_t>(width) * height;
    out.composite.pixels.resize(npx * 4);  // every pixel is written below
    if (want_mv) { out.forward.resize(npx * 2); out.backward.resize(npx * 2); }
    else { out.forward.clear(); out.backward.clear(); }
    // Composite only (no vectors, no layer images): no weights; a touched pixel whose colour
    // sums are zero composites to nothing, so colour zero decides alone.
    const bool with_cov = want_mv || opt.layer_images;
    // The bottom layer, when it is a still one outside any group: copied, not composited (below).
    const Accum* const base =
        !layers.empty() && layers[0].is_static && (groups.empty() || groups[0].first != 0) ? &layers[0].still : nullptr;

    thread_local std::vector<Binned> binned;
    if (binned.size() < layers.size()) binned.resize(layers.size());
    for (std::size_t l = 0; l < layers.size(); ++l) {
        const LayerData& ld = layers[l];
        if (ld.is_static) {
            if (opt.layer_images)
                accum_layer_image(ld.layer, ld.name, ld.still, box_of(ld.still), false, want_mv, ld.fade, out.layers[l]);
            continue;
        }
        Binned& bl = binned[l];
        bin_layer(l, centre[l], bl);
        if (!opt.layer_images) continue;
        // The layer over its box (the EXR part's data window); the tiles fill every pixel.
        LayerFrame& lf = out.layers[l];
        lf.layer = ld.layer;
        lf.name = ld.name;
        lf.x = bl.box.x0;
        lf.y = bl.box.y0;
        lf.image.width = bl.box.x1 - bl.box.x0;
        lf.image.height = bl.box.y1 - bl.box.y0;
        const auto n = static_cast<std::size_t>(lf.image.width) * lf.image.height;
        lf.image.pixels.resize(n * 4);
        if (want_mv) { lf.forward.resize(n * 2); lf.backward.resize(n * 2); }
        else { lf.forward.clear(); lf.backward.clear(); }
    }

    // Band by band (kBinH rows of the frame, in cache while every layer draws into it): the
    // composite C and with vectors the moving layers' alpha-weighted vectors V (forward,
    // backward) are made in place in the frame, and the moving layers' visible share W in a
    // band buffer. A band's layer is drawn tile by tile (draw_bin).
    thread_local TileSums sums;
    thread_local BandSetups band;
    thread_local EdgeFlags flags;  // the outline flags of the band and layer being drawn
    thread_local std::vector<float> band_w;
    thread_local std::vector<std::uint8_t> moved;
    if (want_mv) band_w.resize(static_cast<std::size_t>(width) * kBinH);
    const int bw = (width + kBinW - 1) / kBinW, bh = (height + kBinH - 1) / kBinH;
    moved.resize(static_cast<std::size_t>(bw));
    float* const comp = out.composite.pixels.data();
    float* const fwd = want_mv ? out.forward.data() : nullptr;
    float* const bwd = want_mv ? out.backward.data() : nullptr;
    // Faded groups: the box their layers draw in this frame, and per nesting level a backdrop.
    thread_local std::vector<Box> group_box;
    thread_local std::vector<Backdrop> backdrops;
    thread_local std::vector<std::size_t> open_groups;
    group_box.assign(groups.size(), Box{});
    for (std::size_t g = 0; g < groups.size(); ++g)
        for (int l = groups[g].first; l <= groups[g].last; ++l) {
            const LayerData& ld = layers[static_cast<std::size_t>(l)];
            group_box[g].add(ld.is_static ? box_of(ld.still) : binned[static_cast<std::size_t>(l)].box);
        }
    if (backdrops.size() < groups.size()) backdrops.resize(groups.size());
    open_groups.resize(groups.size());
    for (int by = 0; by < bh; ++by) {
        const int y0 = by * kBinH, y1 = std::min(height, y0 + kBinH);
        const std::size_t band0 = static_cast<std::size_t>(y0) * width, band_n = static_cast<std::size_t>(y1 - y0) * width;
        float* const W = want_mv ? band_w.data() - band0 : nullptr;  // W[o] for frame pixel o of the band
        // "Over" onto nothing is a copy: a still bottom layer (a painted background) initialises
        // the composite over its box, zero around it (the overscan, a background smaller than
        // the frame).
        if (base) {
            if (base->x0 == 0 && base->w == width && base->y0 <= y0 && base->y0 + base->h >= y1) {
                std::copy_n(&base->rgba[(band0 - static_cast<std::size_t>(base->y0) * width) * 4], band_n * 4, comp + band0 * 4);
            } else {
                std::fill_n(comp + band0 * 4, band_n * 4, 0.0f);
                for (int y = std::max(y0, base->y0); y < std::min(y1, base->y0 + base->h); ++y)
                    std::copy_n(&base->rgba[static_cast<std::size_t>(y - base->y0) * base->w * 4], static_cast<std::size_t>(base->w) * 4,
                                comp + (static_cast<std::size_t>(y) * width + base->x0) * 4);
            }
        } else {
            std::fill_n(comp + band0 * 4, band_n * 4, 0.0f);
        }
        if (want_mv) {
            std::fill_n(band_w.data(), band_n, 0.0f);
            std::fill_n(fwd + band0 * 2, band_n * 2, 0.0f);
            std::fill_n(bwd + band0 * 2, band_n * 2, 0.0f);
        }
        std::fill(moved.begin(), moved.end(), std::uint8_t{0});
        // Composite and vectors by over_px(), divided by the moving share at the end.
        auto draw_layer_band = [&](std::size_t l) {
            const LayerData& ld = layers[l];
            if (ld.is_static) {
                if (l == 0 && base) return;
                const Accum& st = ld.still;
                const int xa = st.x0, xb = st.x0 + st.w;
                for (int y = std::max(y0, st.y0); y < std::min(y1, st.y0 + st.h); ++y)
                    for (int x = xa; x < xb; ++x) {
                        const float* L = &st.rgba[(static_cast<std::size_t>(y - st.y0) * st.w + (x - st.x0)) * 4];
                        // Nothing drawn here: "over" would leave colour and vectors as they are.
                        if (L[0] == 0.0f && L[1] == 0.0f && L[2] == 0.0f && L[3] == 0.0f) continue;
                        const std::size_t o = static_cast<std::size_t>(y) * width + x;
                        over_px(L, nullptr, nullptr, comp + o * 4, want_mv ? W + o : nullptr, want_mv ? fwd + o * 2 : nullptr,
                                want_mv ? bwd + o * 2 : nullptr, ld.blend);
                    }
                return;
            }
            const Binned& bl = binned[l];
            const Box& box = bl.box;
            if (box.empty() || y1 <= box.y0 || y0 >= box.y1) return;
            setup_band(l, centre[l], want_mv ? &mv[l] : nullptr, bl, by, band);
            band_flags(bl, by, flags);
            for (int bx = box.x0 / kBinW; bx <= (box.x1 - 1) / kBinW; ++bx) {
                const Tile tile{bx * kBinW, y0, std::min(width, bx * kBinW + kBinW), y1};
                const Box u = draw_bin(l, band, flags, bx, tile, with_cov, want_mv, sums);
#if defined(__SSE2__)
                // Composite only, "over": finalise_px() and over_px() with one pixel as one vector
                // (the same operations per channel, so the same bytes).
                if (!with_cov && ld.blend == BlendMode::Normal) {
                    const __m128 zero = _mm_setzero_ps();
                    for (int y = u.y0; y < u.y1; ++y) {
                        const float* L = &sums.rgba[tile.at(u.x0, y) * 4];
                        float* C = comp + (static_cast<std::size_t>(y) * width + u.x0) * 4;
                        for (int x = 0; x < u.x1 - u.x0; ++x, L += 4, C += 4) {
                            __m128 l4 = _mm_loadu_ps(L);
                            if (_mm_movemask_ps(_mm_cmpeq_ps(l4, zero)) == 0xF) continue;
                            float a = L[3];
                            const float k = (a > 1.0f ? 1.0f / a : 1.0f) * ld.opacity;
                            if (k != 1.0f) {
                                l4 = _mm_mul_ps(l4, _mm_set1_ps(k));
                                if (_mm_movemask_ps(_mm_cmpeq_ps(l4, zero)) == 0xF) continue;
                                a = _mm_cvtss_f32(_mm_shuffle_ps(l4, l4, _MM_SHUFFLE(3, 3, 3, 3)));
                            }
                            _mm_storeu_ps(C, _mm_add_ps(l4, _mm_mul_ps(_mm_set1_ps(1.0f - a), _mm_loadu_ps(C))));
                        }
                    }
                } else
#endif
                for (int y = u.y0; y < u.y1; ++y)
                    for (int x = u.x0; x < u.x1; ++x) {
                        const std::size_t i = tile.at(x, y), o = static_cast<std::size_t>(y) * width + x;
                        float* L = &sums.rgba[i * 4];
                        if (!with_cov) {
                            if (L[0] == 0.0f && L[1] == 0.0f && L[2] == 0.0f && L[3] == 0.0f) continue;
                            finalise_px(L, 1.0f, nullptr, nullptr, ld.opacity);
                        } else {
                            // finalise()
                            const float c = sums.cov[i];
                            if (c <= 0) continue;
                            finalise_px(L, c, want_mv ? &sums.fwd[i * 2] : nullptr, want_mv ? &sums.bwd[i * 2] : nullptr,
                                        ld.opacity);
                        }
                        if (L[0] == 0.0f && L[1] == 0.0f && L[2] == 0.0f && L[3] == 0.0f) continue;
                        if (want_mv)
                            over_px(L, &sums.fwd[i * 2], &sums.bwd[i * 2], comp + o * 4, W + o, fwd + o * 2, bwd + o * 2,
                                    ld.blend);
                        else over_px(L, nullptr, nullptr, comp + o * 4, nullptr, nullptr, nullptr, ld.blend);
                    }
                if (opt.layer_images) {
                    // The tile's part of the layer's box (zero where nothing was drawn).
                    LayerFrame& lf = out.layers[l];
                    const int xa = std::max(tile.x0, box.x0), xb = std::min(tile.x1, box.x1);
                    const auto m = static_cast<std::size_t>(xb - xa);
                    for (int y = std::max(tile.y0, box.y0); y < std::min(tile.y1, box.y1); ++y) {
                        const std::size_t i = tile.at(xa, y);
                        const std::size_t d = static_cast<std::size_t>(y - box.y0) * lf.image.width + (xa - box.x0);
                        copy_faded(&sums.rgba[i * 4], m * 4, ld.fade, &lf.image.pixels[d * 4]);
                        if (want_mv) {
                            std::copy_n(&sums.fwd[i * 2], m * 2, &lf.forward[d * 2]);
                            std::copy_n(&sums.bwd[i * 2], m * 2, &lf.backward[d * 2]);
                        }
                    }
                }
                if (u.empty()) continue;
                moved[static_cast<std::size_t>(bx)] = 1;
                const auto m = static_cast<std::size_t>(u.x1 - u.x0);
                for (int y = u.y0; y < u.y1; ++y) {
                    const std::size_t i = tile.at(u.x0, y);
                    std::fill_n(&sums.rgba[i * 4], m * 4, 0.0f);
                    if (with_cov) std::fill_n(&sums.cov[i], m, 0.0f);
                    if (want_mv) { std::fill_n(&sums.fwd[i * 2], m * 2, 0.0f); std::fill_n(&sums.bwd[i * 2], m * 2, 0.0f); }
                }
            }
        };
        // Layer by layer, keeping the backdrop of each faded group as it opens and fading back to
        // it after its last layer (Impl::groups).
        std::size_t next_group = 0;
        int depth = 0;  // open groups: open_groups[0..depth), their backdrops in backdrops[0..depth)
        const Box band_rows{0, y0, width, y1};
        for (std::size_t l = 0; l < layers.size(); ++l) {
            for (; next_group < groups.size() && groups[next_group].first == static_cast<int>(l); ++next_group) {
                open_groups[static_cast<std::size_t>(depth)] = next_group;
                backdrop(backdrops[static_cast<std::size_t>(depth++)], true, groups[next_group], intersect(group_box[next_group], band_rows),
                         comp, W ? band_w.data() : nullptr, y0, fwd, bwd);
            }
            draw_layer_band(l);
            while (depth > 0 && groups[open_groups[static_cast<std::size_t>(depth) - 1]].last == static_cast<int>(l)) {
                const std::size_t g = open_groups[static_cast<std::size_t>(--depth)];
                backdrop(backdrops[static_cast<std::size_t>(depth)], false, groups[g], intersect(group_box[g], band_rows),
                         comp, W ? band_w.data() : nullptr, y0, fwd, bwd);
            }
        }
        // V / W: the moving layers' vectors, weighted by their visible share. Still layers (zero
        // vectors) do not dilute them: a leaf's anti-aliased edge over the painted background
        // moves with the leaf, which is what a warp along the vectors needs there. Where no
        // moving layer drew, V and W are (signed) zeros, which V x 0 keeps.
        if (want_mv)
            for (int bx = 0; bx < bw; ++bx) {
                if (!moved[static_cast<std::size_t>(bx)]) continue;
                for (int y = y0; y < y1; ++y)
                    for (int x = bx * kBinW; x < std::min(width, bx * kBinW + kBinW); ++x) {
                        const std::size_t o = static_cast<std::size_t>(y) * width + x;
                        divide_by_share(W[o], fwd + o * 2, bwd + o * 2);
                    }
            }
    }
}

FrameImage Renderer::render(const Motion& motion, double t) const {
    FrameImage f;
    render_into(motion, t, f);
    return f;
}

void Renderer::render_into(const Motion& motion, double t, FrameImage& out) const { impl_->render(&motion, nullptr, t, out); }

void Renderer::render_pose(const Pose& pose, FrameImage& out) const { impl_->render(nullptr, &pose, 0.0, out); }

std::vector<IdMatteLayer> Renderer::Impl::id_layers(const FrameImage& f) const {
    std::vector<IdMatteLayer> ids(f.layers.size());
    for (std::size_t l = 0; l < ids.size(); ++l)
        ids[l] = {&f.layers[l], opt.layer_ids[static_cast<std::size_t>(f.layers[l].layer)], layers[l].fade};
    return ids;
}

std::vector<IdMatteGroup> Renderer::Impl::id_groups() const {
    std::vector<IdMatteGroup> gs;
    for (const GroupSpan& g : groups) gs.push_back({g.first, g.last, g.opacity});
    return gs;
}

void Renderer::Impl::id_pass(FrameImage& out) const {
    if (opt.id_matte_ranks <= 0) {
        out.id_matte.clear();
        return;
    }
    id_mattes(out.width, out.height, id_layers(out), id_groups(), opt.id_matte_ranks, out.id_matte);
}

int worker_count(int threads, long count) {
    const int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    return static_cast<int>(std::clamp<long>(count, 1, n));
}

int frames_at_once(int wanted, std::size_t frame_bytes, std::size_t budget) {
    wanted = std::max(1, wanted);
    if (frame_bytes == 0) return wanted;
    return static_cast<int>(std::clamp<std::size_t>(budget / frame_bytes, 1, static_cast<std::size_t>(wanted)));
}

Status render_frames(const Renderer& renderer, const Motion& motion, long count,
                     const std::function<double(long)>& time_of,
                     const std::function<Status(long, const FrameImage&)>& sink, int threads) {
    if (count <= 0) return {};
    const int n = worker_count(threads, count);
    std::atomic<long> next{0};
    std::atomic<bool> stop{false};
    std::mutex m;
    long failed_index = -1;
    Status failed;
    auto work = [&] {
        FrameImage frame;
        for (;;) {
            if (stop.load()) return;
            const long i = next.fetch_add(1);
            if (i >= count) return;
            renderer.render_into(motion, time_of(i), frame);
            Status s = sink(i, frame);
            if (!s) {
                std::lock_guard<std::mutex> lock(m);
                if (failed_index < 0 || i < failed_index) { failed_index = i; failed = s; }
                stop.store(true);
            }
        }
    };
    std::vector<std::thread> pool;
    for (int k = 1; k < n; ++k) pool.emplace_back(work);
    work();
    for (auto& th : pool) th.join();
    return failed;
}

}  // namespace dyntex::render
