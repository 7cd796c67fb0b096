// Which pixels a deformed card triangle covers, and the pixel loop that draws it: vertices
// snapped to 1/256 px, exact integer edge functions with the top-left rule at pixel centres,
// 16 samples where an outline edge of the mesh may pass (outline_edges, drop_clear_outlines),
// the texture and vector planes of a triangle (setup_triangle), and raster() / raster_pair()
// over a box of a target's pixels.
// Internal to renderer.cpp: included by it only, in its translation unit (an anonymous
// namespace, so the pixel loop inlines as it did in one file). How a frame is made is at the top
// of renderer.cpp.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#include <xmmintrin.h>
#endif

#include <glm/glm.hpp>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "texture.hpp"

namespace dyntex::render {
namespace {

// Fixed-point sub-pixel precision of the coverage rasteriser: 1/256 px.
constexpr int kSubBits = 8;
constexpr std::int64_t kOne = 1 << kSubBits;
constexpr int kSamples = 16;
// n-rooks pattern: sample s at ((s + 0.5) / 16, (perm[s] + 0.5) / 16) of the pixel, so both
// horizontal and vertical edges get 16 coverage levels.
constexpr int kPerm[kSamples] = {0, 5, 10, 15, 4, 9, 14, 3, 8, 13, 2, 7, 12, 1, 6, 11};
constexpr double kMaxCoord = 65536.0;  // px: vertices are clamped to +-this (keeps int64 exact)
// Sample s's offset from the pixel centre, in 1/256 px.
constexpr auto kSubDX = [] {
    std::array<std::int64_t, kSamples> d{};
    for (int s = 0; s < kSamples; ++s) d[static_cast<std::size_t>(s)] = (kOne * (2 * s + 1)) / (2 * kSamples) - kOne / 2;
    return d;
}();
constexpr auto kSubDY = [] {
    std::array<std::int64_t, kSamples> d{};
    for (int s = 0; s < kSamples; ++s) d[static_cast<std::size_t>(s)] = (kOne * (2 * kPerm[s] + 1)) / (2 * kSamples) - kOne / 2;
    return d;
}();
constexpr auto narrow32 = [](const std::array<std::int64_t, kSamples>& d) {
    std::array<std::int32_t, kSamples> r{};
    for (std::size_t s = 0; s < kSamples; ++s) r[s] = static_cast<std::int32_t>(d[s]);
    return r;
};
constexpr auto kSubDX32 = narrow32(kSubDX), kSubDY32 = narrow32(kSubDY);
// (dy_s, dx_s) of each sample as 16-bit pairs, for pmaddwd in TriangleRaster::make_off().
alignas(16) constexpr auto kSubPairs = [] {
    std::array<std::int16_t, 2 * kSamples> p{};
    for (std::size_t s = 0; s < kSamples; ++s) {
        p[2 * s] = static_cast<std::int16_t>(kSubDY[s]);
        p[2 * s + 1] = static_cast<std::int16_t>(kSubDX[s]);
    }
    return p;
}();
// Pixel index of a coordinate in 1/256 px, rounded down / up.
inline std::int64_t floor_div(std::int64_t a) { return a >= 0 ? a / kOne : -((-a + kOne - 1) / kOne); }
inline std::int64_t ceil_div(std::int64_t a) { return a >= 0 ? (a + kOne - 1) / kOne : -((-a) / kOne); }
// The pixels [first, end) a triangle whose snapped corners span lo..hi (1/256 px) along one axis
// can touch, clipped to [0, limit): its setup's box, and the bands it is sorted into.
inline void pixel_span(std::int64_t lo, std::int64_t hi, int limit, int& first, int& end) {
    first = std::max(0, static_cast<int>(floor_div(lo)));
    end = std::min(limit, static_cast<int>(floor_div(hi)) + 1);
}
// Bits set in a byte (a table: std::popcount is a libgcc call without -mpopcnt).
constexpr auto kPop8 = [] {
    std::array<std::uint8_t, 256> t{};
    for (unsigned i = 0; i < 256; ++i) t[i] = static_cast<std::uint8_t>(std::popcount(i));
    return t;
}();
// Share of a fully transparent texel's coverage in the motion-vector weight.
constexpr float kVectorFloor = 1e-3f;

inline double clamp_coord(double v) {
    if (!std::isfinite(v)) return kMaxCoord;
    return std::clamp(v, -kMaxCoord, kMaxCoord);
}
// llround(v * 256): round half away from zero, inline (this runs for every triangle corner).
inline std::int64_t snap(double v) {
    const double x = clamp_coord(v) * static_cast<double>(kOne);
    auto r = static_cast<std::int64_t>(x);  // toward zero
    const double f = x - static_cast<double>(r);
    if (f >= 0.5) ++r;
    else if (f <= -0.5) --r;
    return r;
}

struct Affine {  // a(x, y) = a0 + ax * x + ay * y, x y in px
    double a0 = 0, ax = 0, ay = 0;
    [[nodiscard]] double at(double x, double y) const { return a0 + ax * x + ay * y; }
};

// Plane through three (x, y, value) points; false when the triangle is degenerate.
bool plane(const glm::dvec2 p[3], const double v[3], double det, Affine& out) {
    const double e1x = p[1].x - p[0].x, e1y = p[1].y - p[0].y;
    const double e2x = p[2].x - p[0].x, e2y = p[2].y - p[0].y;
    const double d1 = v[1] - v[0], d2 = v[2] - v[0];
    out.ax = (d1 * e2y - d2 * e1y) / det;
    out.ay = (d2 * e1x - d1 * e2x) / det;
    out.a0 = v[0] - out.ax * p[0].x - out.ay * p[0].y;
    return std::isfinite(out.ax) && std::isfinite(out.ay);
}

struct TriangleIn {
    glm::dvec2 p[3];     // px, deformed
    std::int64_t X[3], Y[3];  // p snapped to 1/256 px (snap())
    glm::dvec2 st[3];    // texel coordinates of level 0 (texel_coords())
    const float* mv[3];  // per vertex (fx, fy, bx, by), or nullptr
};

// Per triangle, which of its edges (k -> k+1) no other triangle of the mesh shares: the mesh's
// outline (and its tears), where coverage must be anti-aliased. Inside the mesh, neighbours
// split every pixel centre exactly by the top-left rule, so one centre sample decides.
std::vector<std::uint8_t> outline_edges(const CardMesh& mesh) {
    struct E { int a, b, tri, k; };
    std::vector<E> edges;
    edges.reserve(mesh.triangles.size() * 3);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) {
            const int a = mesh.triangles[t][static_cast<std::size_t>(k)], b = mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)];
            edges.push_back({std::min(a, b), std::max(a, b), static_cast<int>(t), k});
        }
    std::sort(edges.begin(), edges.end(), [](const E& x, const E& y) {
        return x.a != y.a ? x.a < y.a : x.b != y.b ? x.b < y.b : x.tri < y.tri;
    });
    std::vector<std::uint8_t> out(mesh.triangles.size(), 7);
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j].a == edges[i].a && edges[j].b == edges[i].b) ++j;
        if (j - i == 2)  // exactly two triangles: an inner edge (more would be a fold: keep AA)
            for (std::size_t e = i; e < j; ++e)
                out[static_cast<std::size_t>(edges[e].tri)] &= static_cast<std::uint8_t>(~(1u << edges[e].k));
        i = j;
    }
    return out;
}

// Outline edges along which the layer is transparent (alpha 0 on every texel within 1.5 texels of
// the edge at rest) drop the flag: whatever coverage such an edge gives, the texels it can blend
// add nothing, so the pixel-centre rule draws the same picture there. Most of a card's outline
// runs through the transparent margin of its cells; only tears and borders through paint keep
// the 16-sample coverage.
void drop_clear_outlines(const CardMesh& mesh, const ImageRGBA& im, std::vector<std::uint8_t>& outline) {
    const glm::dvec2 size(im.width, im.height);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        for (int k = 0; k < 3; ++k) {
            if (!((outline[t] >> k) & 1u)) continue;
            const glm::dvec2 a = mesh.vertices[static_cast<std::size_t>(mesh.triangles[t][static_cast<std::size_t>(k)])].uv * size;
            const glm::dvec2 b = mesh.vertices[static_cast<std::size_t>(mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)])].uv * size;
            constexpr double kBand = 1.5;  // texels
            const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x, b.x) - kBand)));
            const int x1 = std::min(im.width - 1, static_cast<int>(std::floor(std::max(a.x, b.x) + kBand)));
            const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y, b.y) - kBand)));
            const int y1 = std::min(im.height - 1, static_cast<int>(std::floor(std::max(a.y, b.y) + kBand)));
            const glm::dvec2 d = b - a;
            const double dd = glm::dot(d, d);
            bool paint = !(std::isfinite(dd));
            for (int y = y0; y <= y1 && !paint; ++y)
                for (int x = x0; x <= x1 && !paint; ++x) {
                    if (im.at(x, y)[3] == 0.0f) continue;
                    const glm::dvec2 c(x + 0.5, y + 0.5);
                    const double u = dd > 0 ? std::clamp(glm::dot(c - a, d) / dd, 0.0, 1.0) : 0.0;
                    const glm::dvec2 q = a + u * d - c;
                    paint = glm::dot(q, q) <= kBand * kBand;
                }
            if (!paint) outline[t] = static_cast<std::uint8_t>(outline[t] & ~(1u << k));
        }
    }
}

// One triangle as the pixel loop needs it, set up once per frame (see the header for the
// coverage rule). Vertices snapped to 1/256 px and ordered for positive orientation.
struct Setup {
    std::int64_t vx[3], vy[3];
    int px0, px1, py0, py1;  // pixel box, clipped to the canvas
    Affine S, T;             // texel coordinates at a pixel position (level 0)
    int lev0;                // mip level and blend towards the next (trilinear)
    float lev_frac;
    double lev_scale;        // 2^-lev0
    bool copy;               // a pure integer translation of the texture: copy texels
    int copy_dx, copy_dy;
};

// Where a triangle is drawn: premultiplied colour, vector weight and (optionally) weighted
// vectors per pixel of the box [x0, x0 + w) x [y0, y0 + h), pixel (x, y) at (y - y0) * w + x - x0.
struct Target {
    float* rgba;
    float* cov;  // nullptr: not kept (composite only, where a pixel without colour is not drawn)
    float* fwd;  // nullptr without vectors (and then with cov)
    float* bwd;
    int x0, y0, w, h;
};

// Sets up the triangle; false when it draws nothing (outside the canvas, degenerate). With
// `M`, also the planes of its four per-vertex vector components.
bool setup_triangle(const TriangleIn& tri, const Texture& tex, int width, int height, Setup& st, Affine* M) {
    const std::int64_t* X = tri.X;
    const std::int64_t* Y = tri.Y;
    int order[3] = {0, 1, 2};
    const std::int64_t area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
    if (area == 0) return false;
    if (area < 0) std::swap(order[1], order[2]);  // positive orientation: E > 0 inside
    for (int k = 0; k < 3; ++k) { st.vx[k] = X[order[k]]; st.vy[k] = Y[order[k]]; }
    const std::int64_t minx = std::min({X[0], X[1], X[2]}), maxx = std::max({X[0], X[1], X[2]});
    const std::int64_t miny = std::min({Y[0], Y[1], Y[2]}), maxy = std::max({Y[0], Y[1], Y[2]});
    pixel_span(minx, maxx, width, st.px0, st.px1);
    pixel_span(miny, maxy, height, st.py0, st.py1);
    if (st.px0 >= st.px1 || st.py0 >= st.py1) return false;

    // Texture coordinates and motion vectors: affine in the pixel position, from the unsnapped
    // double vertices (so the rest pose maps pixel centres exactly onto texel centres).
    const double det = (tri.p[1].x - tri.p[0].x) * (tri.p[2].y - tri.p[0].y) -
                       (tri.p[2].x - tri.p[0].x) * (tri.p[1].y - tri.p[0].y);
    if (det == 0 || !std::isfinite(det)) return false;
    Affine& S = st.S;
    Affine& T = st.T;
    {
        const double sv[3] = {tri.st[0].x, tri.st[1].x, tri.st[2].x};
        const double tv[3] = {tri.st[0].y, tri.st[1].y, tri.st[2].y};
        if (!plane(tri.p, sv, det, S) || !plane(tri.p, tv, det, T)) return false;
    }
    if (M)
        for (int c = 0; c < 4; ++c) {
            const double v[3] = {tri.mv[0][c], tri.mv[1][c], tri.mv[2][c]};
            if (!plane(tri.p, v, det, M[c])) return false;
        }

    // Level of detail: texels per pixel along the worse screen axis.
    const double rho = std::sqrt(std::max(S.ax * S.ax + T.ax * T.ax, S.ay * S.ay + T.ay * T.ay));
    st.lev0 = 0;
    st.lev_frac = 0;
    const int top = static_cast<int>(tex.levels.size()) - 1;
    if (rho > 1.0 + 1e-3) {
        const double lod = std::min(static_cast<double>(top), std::log2(rho));
        st.lev0 = static_cast<int>(std::floor(lod));
        st.lev_frac = static_cast<float>(lod - st.lev0);
        if (st.lev0 >= top) { st.lev0 = top; st.lev_frac = 0; }
    }
    st.lev_scale = std::ldexp(1.0, -st.lev0);
    const double s00 = S.at(0.5, 0.5), t00 = T.at(0.5, 0.5);
    st.copy = st.lev0 == 0 && st.lev_frac == 0 && std::abs(S.ax - 1) < 1e-9 && std::abs(S.ay) < 1e-9 &&
              std::abs(T.ax) < 1e-9 && std::abs(T.ay - 1) < 1e-9 &&
              std::abs(s00 - std::round(s00)) < 1e-6 && std::abs(t00 - std::round(t00)) < 1e-6;
    st.copy_dx = st.copy ? static_cast<int>(std::lround(s00)) : 0;
    st.copy_dy = st.copy ? static_cast<int>(std::lround(t00)) : 0;
    return true;
}

// Canvas-wide flags (one byte a pixel, `stamp` where an outline edge of the current draw may
// cross it; see Impl::new_edge_flags()).
struct EdgeFlags {
    std::vector<std::uint8_t> map;  // rows y0.. of the canvas, `width` bytes a row
    std::uint8_t stamp = 0;
    int y0 = 0;
};

// One set-up triangle as the pixel loop draws it: its edge functions, the top-left rule and the
// 16-sample coverage test. raster() and raster_pair() drive it over the pixels of a box.
class TriangleRaster {
public:
    TriangleRaster(const Setup& st, const Affine* M, const Texture& tex, const Target& tg)
        : st_(st), M_(M), tex_(tex), tg_(tg), with_mv_(M != nullptr && tg.fwd != nullptr) {
        // Edge k runs from vertex k to vertex k+1: E_k(P) = (b - a) x (P - a), exact in int64.
        // Top-left rule (y down, this orientation): top edge dy == 0 && dx > 0, left edge dy < 0;
        // a sample exactly on an edge belongs to the triangle only for those edges.
        for (int k = 0; k < 3; ++k) {
            const int n = (k + 1) % 3;
            ex_[k] = st.vx[n] - st.vx[k];
            ey_[k] = st.vy[n] - st.vy[k];
            const bool top_left = (ey_[k] < 0) || (ey_[k] == 0 && ex_[k] > 0);
            bias_[k] = top_left ? 0 : -1;
            reach_[k] = (kOne / 2) * (std::abs(ex_[k]) + std::abs(ey_[k]));  // max |dE| over a pixel from its centre
            // E is affine: one pixel right adds -ey_k * 256, one row down ex_k * 256 (exact).
            right_[k] = -ey_[k] * kOne;
            down_[k] = ex_[k] * kOne;
        }
        narrow_ = reach_[0] < (1 << 29) && reach_[1] < (1 << 29) && reach_[2] < (1 << 29);
    }
    // Biased centre values E_k + bias_k of pixel (px, py): the centre is inside where all three
    // are >= 0, i.e. where their bitwise OR is.
    void centre(int px, int py, std::int64_t b[3]) const {
        const std::int64_t cx = static_cast<std::int64_t>(px) * kOne + kOne / 2;
        const std::int64_t cy = static_cast<std::int64_t>(py) * kOne + kOne / 2;
        for (int k = 0; k < 3; ++k) b[k] = ex_[k] * (cy - st_.vy[k]) - ey_[k] * (cx - st_.vx[k]) + bias_[k];
    }
    [[nodiscard]] const std::int64_t* right() const { return right_; }
    [[nodiscard]] const std::int64_t* down() const { return down_; }

    // Pixel (px, py), at index idx of the target, with biased centre values b0..b2; `flagged`:
    // an outline edge may cross it, so its samples decide. Elsewhere its neighbours across every
    // edge here are triangles of the mesh, which split the pixel centre exactly by the top-left
    // rule, so the centre alone decides.
    [[gnu::always_inline]] void pixel(int px, int py, std::size_t idx, bool flagged, std::int64_t b0, std::int64_t b1,
                                      std::int64_t b2) {
        float c = 1.0f;
        if (!flagged) {
            if ((b0 | b1 | b2) < 0) return;
        } else {
            const std::int64_t ek[3] = {b0 - bias_[0], b1 - bias_[1], b2 - bias_[2]};
            if (ek[0] + reach_[0] < 0 || ek[1] + reach_[1] < 0 || ek[2] + reach_[2] < 0) return;
            // Only edges that pass through the pixel can reject samples.
            unsigned mask = 0xffffu;
            for (int k = 0; k < 3 && mask; ++k) {
                if (ek[k] >= reach_[k]) continue;
                mask &= sample_mask(k, ek[k]);
            }
            if (mask == 0) return;
            c = static_cast<float>(kPop8[mask & 0xffu] + kPop8[mask >> 8]) / kSamples;
        }
        float* dst = &tg_.rgba[idx * 4];
        const double xc = px + 0.5, yc = py + 0.5;
        const float alpha_before = dst[3];
        if (st_.copy) texel(tex_.levels[0], px + st_.copy_dx, py + st_.copy_dy, c, dst);
        else sample(st_.S.at(xc, yc), st_.T.at(xc, yc), c, dst);
        if (!tg_.cov) return;
        // Vector weight: coverage x texture alpha (the visible surface moves the pixel), with a
        // small floor so transparent texels still carry their geometry's vector.
        const float wv = std::max(0.0f, dst[3] - alpha_before) + kVectorFloor * c;
        tg_.cov[idx] += wv;
        if (with_mv_) {
            tg_.fwd[idx * 2 + 0] += wv * static_cast<float>(M_[0].at(xc, yc));
            tg_.fwd[idx * 2 + 1] += wv * static_cast<float>(M_[1].at(xc, yc));
            tg_.bwd[idx * 2 + 0] += wv * static_cast<float>(M_[2].at(xc, yc));
            tg_.bwd[idx * 2 + 1] += wv * static_cast<float>(M_[3].at(xc, yc));
        }
    }

private:
    [[gnu::always_inline]] void sample(double s, double t, float w, float* out) const {
        const int lev0 = st_.lev0;
        const float lev_frac = st_.lev_frac;
        if (lev0 == 0 && lev_frac == 0) { bilinear(tex_.levels[0], s, t, w, out); return; }
        // Trilinear: level L's texel coordinate is (s + 0.5) / 2^L - 0.5.
        const double k0 = st_.lev_scale;
        bilinear(tex_.levels[static_cast<std::size_t>(lev0)], (s + 0.5) * k0 - 0.5, (t + 0.5) * k0 - 0.5, w * (1 - lev_frac), out);
        if (lev_frac > 0) {
            const double k1 = k0 * 0.5;
            bilinear(tex_.levels[static_cast<std::size_t>(lev0) + 1], (s + 0.5) * k1 - 0.5, (t + 0.5) * k1 - 0.5, w * lev_frac, out);
        }
    }
    // E_k at sub-sample s = E_k at the pixel centre + off[k][s] (E is affine), bias folded in.
    // Made for an edge on the first pixel that tests its samples (most triangles have none).
    void make_off(int k) {
        if (narrow_) {
            const auto ex32 = static_cast<std::int32_t>(ex_[k]), ey32 = static_cast<std::int32_t>(ey_[k]);
            const auto b32 = static_cast<std::int32_t>(bias_[k]);
#if defined(__SSE2__)
            // Edges shorter than 128 px: ex * dy - ey * dx as 16-bit pairs, four samples a
            // pmaddwd (the same integers).
            if (ex32 >= -32767 && ex32 <= 32767 && ey32 >= -32767 && ey32 <= 32767) {
                const __m128i m = _mm_set1_epi32(static_cast<std::int32_t>((static_cast<std::uint32_t>(-ey32) << 16) |
                                                                           static_cast<std::uint16_t>(ex32)));
                const __m128i b4 = _mm_set1_epi32(b32);
                for (int q = 0; q < kSamples / 4; ++q) {
                    const __m128i d = _mm_load_si128(reinterpret_cast<const __m128i*>(&kSubPairs[8 * q]));
                    _mm_store_si128(reinterpret_cast<__m128i*>(&off32_[k][4 * q]), _mm_add_epi32(_mm_madd_epi16(d, m), b4));
                }
                have_off_ |= 1u << k;
                return;
            }
#endif
            for (int s = 0; s < kSamples; ++s) off32_[k][s] = ex32 * kSubDY32[s] - ey32 * kSubDX32[s] + b32;
        } else {
            for (int s = 0; s < kSamples; ++s) off_[k][s] = ex_[k] * kSubDY[s] - ey_[k] * kSubDX[s] + bias_[k];
        }
        have_off_ |= 1u << k;
    }
    // Bit s set where sample s is on the inner side of edge k (E + off >= 0).
    unsigned sample_mask(int k, std::int64_t ek) {
        if (!((have_off_ >> k) & 1u)) make_off(k);
#if defined(__SSE2__)
        if (narrow_) {
            const __m128i e4 = _mm_set1_epi32(static_cast<std::int32_t>(ek)), neg1 = _mm_set1_epi32(-1);
            unsigned m = 0;
            for (int q = 0; q < kSamples / 4; ++q) {
                const __m128i o = _mm_load_si128(reinterpret_cast<const __m128i*>(&off32_[k][4 * q]));
                const __m128i ge = _mm_cmpgt_epi32(_mm_add_epi32(e4, o), neg1);
                m |= static_cast<unsigned>(_mm_movemask_ps(_mm_castsi128_ps(ge))) << (4 * q);
            }
            return m;
        }
#endif
        unsigned m = 0;
        if (narrow_) {
            for (int s = 0; s < kSamples; ++s) m |= static_cast<unsigned>(static_cast<std::int32_t>(ek) + off32_[k][s] >= 0) << s;
            return m;
        }
#pragma GCC unroll 16
        for (int s = 0; s < kSamples; ++s) m |= static_cast<unsigned>(ek + off_[k][s] >= 0) << s;
        return m;
    }

    const Setup& st_;
    const Affine* M_;
    const Texture& tex_;
    const Target& tg_;
    bool with_mv_;
    std::int64_t ex_[3], ey_[3], bias_[3], reach_[3], right_[3], down_[3];
    // The sample offsets in 32 bits when every value the sample test adds up fits: |E| < reach
    // where a sample is tested and |off| <= reach + 1, so 2 * reach + 1 < 2^31 suffices (and
    // then |ex|, |ey| < 2^22, so the products fit too).
    bool narrow_ = false;
    unsigned have_off_ = 0;  // bit k: off (or off32) of edge k made
    alignas(16) std::int32_t off32_[3][kSamples];
    std::int64_t off_[3][kSamples];
};

// Draws triangles tr[0..N) over the pixel box [px0, px1) x [py0, py1) of the target: each pixel
// is visited once and drawn by each triangle in turn, as N raster() calls in a row would (the same
// sums in the same order). `flags` (`edge_w` px a row, from canvas row flags.y0 and covering the
// box's rows) holds flags.stamp at the pixels an outline edge may cross; only there are the 16
// samples tested.
template <std::size_t N>
void raster_box(const std::array<TriangleRaster*, N>& tr, int px0, int px1, int py0, int py1, const Target& tg,
                const EdgeFlags& flags, int edge_w) {
    std::int64_t e[N][3], right[N][3], down[N][3];  // e: biased centre values at the row's first pixel
    for (std::size_t t = 0; t < N; ++t) {
        tr[t]->centre(px0, py0, e[t]);
        for (int k = 0; k < 3; ++k) { right[t][k] = tr[t]->right()[k]; down[t][k] = tr[t]->down()[k]; }
    }
    const int n = px1 - px0;
    for (int py = py0; py < py1; ++py) {
        const std::uint8_t* erow = flags.map.data() + static_cast<std::size_t>(py - flags.y0) * edge_w + px0;
        const std::size_t row = static_cast<std::size_t>(py - tg.y0) * tg.w + (px0 - tg.x0);
        std::int64_t b[N][3];
#pragma GCC unroll 2
        for (std::size_t t = 0; t < N; ++t)
            for (int k = 0; k < 3; ++k) b[t][k] = e[t][k];
        for (int i = 0; i < n; ++i) {
            const bool flagged = erow[i] == flags.stamp;
#pragma GCC unroll 2
            for (std::size_t t = 0; t < N; ++t) {
                tr[t]->pixel(px0 + i, py, row + static_cast<std::size_t>(i), flagged, b[t][0], b[t][1], b[t][2]);
                for (int k = 0; k < 3; ++k) b[t][k] += right[t][k];
            }
        }
#pragma GCC unroll 2
        for (std::size_t t = 0; t < N; ++t)
            for (int k = 0; k < 3; ++k) e[t][k] += down[t][k];
    }
}

// Draws a set-up triangle into the target, clipped to it (see raster_box()).
void raster(const Setup& st, const Affine* M, const Texture& tex, const Target& tg, const EdgeFlags& flags,
            int edge_w) {
    const int px0 = std::max(st.px0, tg.x0), px1 = std::min(st.px1, tg.x0 + tg.w);
    const int py0 = std::max(st.py0, tg.y0), py1 = std::min(st.py1, tg.y0 + tg.h);
    if (px0 >= px1 || py0 >= py1) return;
    TriangleRaster r(st, M, tex, tg);
    raster_box<1>({&r}, px0, px1, py0, py1, tg, flags, edge_w);
}

// Two triangles that follow each other in mesh order and share an edge (a card cell's halves),
// over the union of their boxes, clipped to the target: each pixel visited once, not twice.
void raster_pair(const Setup& sa, const Setup& sb, const Affine* Ma, const Affine* Mb, const Texture& tex,
                 const Target& tg, const EdgeFlags& flags, int edge_w) {
    const int px0 = std::max(std::min(sa.px0, sb.px0), tg.x0), px1 = std::min(std::max(sa.px1, sb.px1), tg.x0 + tg.w);
    const int py0 = std::max(std::min(sa.py0, sb.py0), tg.y0), py1 = std::min(std::max(sa.py1, sb.py1), tg.y0 + tg.h);
    if (px0 >= px1 || py0 >= py1) return;
    TriangleRaster a(sa, Ma, tex, tg), b(sb, Mb, tex, tg);
    raster_box<2>({&a, &b}, px0, px1, py0, py1, tg, flags, edge_w);
}

}  // namespace
}  // namespace dyntex::render
