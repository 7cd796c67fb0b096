#pragma once
// Small geometry and mask helpers shared by the rig room's sources (private header).
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>

#include "dyntex/core/image.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace dyntex::rig_detail {

/// Opaque mask of a layer image: 1 where alpha > threshold.
inline std::vector<std::uint8_t> opaque_mask(const ImageRGBA& img, double threshold, long* count) {
    const std::size_t n = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
    std::vector<std::uint8_t> m(n, 0);
    long c = 0;
    const float thr = static_cast<float>(threshold);
    const float* p = img.pixels.data();
    for (std::size_t i = 0; i < n; ++i) {
        const bool o = p[i * 4 + 3] > thr;
        m[i] = o ? 1 : 0;
        c += o ? 1 : 0;
    }
    if (count) *count = c;
    return m;
}

/// Opacity of 16 pixels as bits (bit i: pixel i's alpha > thr); `a` points at pixel 0's alpha,
/// pixels are 4 floats apart. The float alpha is 16 bytes a pixel: this read is the bound.
inline unsigned opaque_bits16(const float* a, float thr) {
#if defined(__SSE2__)
    const __m128 t = _mm_set1_ps(thr);
    const float* p = a - 3;  // pixel 0's red
    unsigned bits = 0;
    for (int q = 0; q < 4; ++q, p += 16) {
        // [r g b a] x 4 pixels -> their 4 alphas.
        const __m128 lo = _mm_unpackhi_ps(_mm_loadu_ps(p), _mm_loadu_ps(p + 4));
        const __m128 hi = _mm_unpackhi_ps(_mm_loadu_ps(p + 8), _mm_loadu_ps(p + 12));
        bits |= static_cast<unsigned>(_mm_movemask_ps(_mm_cmpgt_ps(_mm_movehl_ps(hi, lo), t))) << (4 * q);
    }
    return bits;
#else
    unsigned bits = 0;
    for (int i = 0; i < 16; ++i) bits |= (a[4 * i] > thr ? 1u : 0u) << i;
    return bits;
#endif
}

/// Appends the opaque runs (alpha > thr) of one image row as [first, last] column pairs to
/// `runs`; returns the row's opaque pixel count. Groups of 16 pixels that continue the current
/// state (all background or all opaque: most of them) cost one comparison; the others are walked
/// by their state changes (bit scans, no population count: that is a library call without POPCNT).
inline long row_runs(const float* alpha, int w, float thr, std::vector<int>& runs) {
    const std::size_t first = runs.size();
    unsigned prev = 0;  // state of the pixel before the group: 0 background, 1 opaque
    int start = 0;
    auto group = [&](unsigned bits, int x0, int n) {
        const unsigned full = (1u << n) - 1;  // n <= 16
        if (bits == (prev ? full : 0u)) return;
        unsigned change = (bits ^ ((bits << 1) | prev)) & full;  // bit i: pixel i differs from i-1
        while (change) {
            const int i = std::countr_zero(change);
            if ((bits >> i) & 1u) start = x0 + i;
            else { runs.push_back(start); runs.push_back(x0 + i - 1); }
            change &= change - 1;
        }
        prev = (bits >> (n - 1)) & 1u;
    };
    int x = 0;
    for (; x + 16 <= w; x += 16) group(opaque_bits16(alpha + 4 * x, thr), x, 16);
    if (x < w) {
        unsigned bits = 0;
        for (int i = 0; x + i < w; ++i) bits |= (alpha[4 * (x + i)] > thr ? 1u : 0u) << i;
        group(bits, x, w - x);
    }
    if (prev) { runs.push_back(start); runs.push_back(w - 1); }
    long opaque = 0;
    for (std::size_t k = first; k < runs.size(); k += 2) opaque += runs[k + 1] - runs[k] + 1;
    return opaque;
}

/// Opaque pixels (alpha > thr) of a whole image: a streaming count (one compare a pixel).
inline long count_opaque(const ImageRGBA& img, float thr) {
    const std::size_t n = static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height);
    const float* p = img.pixels.data();
    long c = 0;
    std::size_t i = 0;
#if defined(__SSE2__)
    // r, g, b against +inf never count; lane 3 (alpha) against thr. Lanes hold -1 per hit.
    const __m128 t = _mm_set_ps(thr, std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                                std::numeric_limits<float>::infinity());
    while (i + 4 <= n) {
        const std::size_t e = std::min(n & ~std::size_t{3}, i + (std::size_t{1} << 20));  // no lane overflow
        __m128i a0 = _mm_setzero_si128(), a1 = _mm_setzero_si128();
        for (; i + 4 <= e; i += 4) {
            const float* q = p + 4 * i;
            a0 = _mm_sub_epi32(a0, _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(q), t)));
            a1 = _mm_sub_epi32(a1, _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(q + 4), t)));
            a0 = _mm_sub_epi32(a0, _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(q + 8), t)));
            a1 = _mm_sub_epi32(a1, _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(q + 12), t)));
        }
        alignas(16) std::int32_t lanes[4];
        _mm_store_si128(reinterpret_cast<__m128i*>(lanes), _mm_add_epi32(a0, a1));
        c += lanes[3];
    }
#endif
    for (; i < n; ++i) c += p[4 * i + 3] > thr ? 1 : 0;
    return c;
}

/// Uniform grid over segments for nearest-segment queries (nearest-bone fill). Distances by
/// d2(): each segment's direction and 1/|AB|^2 kept, so a distance needs no division (the same
/// value for a segment and point everywhere in the index, which is all the comparisons need).
class SegmentIndex {
public:
    SegmentIndex(const std::vector<glm::dvec2>& a, const std::vector<glm::dvec2>& b, double cell)
        : a_(a), cell_(std::max(cell, 4.0)) {
        if (a_.empty()) return;
        ab_.resize(a_.size());
        inv_.resize(a_.size());
        glm::dvec2 lo = a_[0], hi = a_[0];
        for (std::size_t i = 0; i < a_.size(); ++i) {
            lo = glm::min(lo, glm::min(a_[i], b[i]));
            hi = glm::max(hi, glm::max(a_[i], b[i]));
            ab_[i] = b[i] - a_[i];
            const double l2 = glm::dot(ab_[i], ab_[i]);
            inv_[i] = l2 > 0 ? 1.0 / l2 : 0.0;
        }
        lo_ = lo;
        nx_ = static_cast<int>((hi.x - lo.x) / cell_) + 1;
        ny_ = static_cast<int>((hi.y - lo.y) / cell_) + 1;
        // Cells as one flat list (counts, then offsets, then the segment indices ascending).
        start_.assign(static_cast<std::size_t>(nx_) * ny_ + 1, 0);
        auto each_cell = [&](std::size_t i, auto&& f) {
            const glm::dvec2 l = glm::min(a_[i], b[i]), h = glm::max(a_[i], b[i]);
            const int x0 = cx(l.x), x1 = cx(h.x), y0 = cy(l.y), y1 = cy(h.y);
            for (int y = y0; y <= y1; ++y)
                for (int x = x0; x <= x1; ++x) f(static_cast<std::size_t>(y) * nx_ + x);
        };
        for (std::size_t i = 0; i < a_.size(); ++i) each_cell(i, [&](std::size_t c) { ++start_[c + 1]; });
        for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
        items_.resize(static_cast<std::size_t>(start_.back()));
        std::vector<int> next(start_.begin(), start_.end() - 1);
        for (std::size_t i = 0; i < a_.size(); ++i)
            each_cell(i, [&](std::size_t c) { items_[static_cast<std::size_t>(next[c]++)] = static_cast<int>(i); });
    }
    /// Squared distance from p to segment i: |p - (a + t ab)|^2, t = clamp((p - a).ab / |ab|^2).
    [[nodiscard]] double d2(int i, glm::dvec2 p) const {
        const auto k = static_cast<std::size_t>(i);
        const glm::dvec2 ap = p - a_[k];
        const double t = std::clamp(glm::dot(ap, ab_[k]) * inv_[k], 0.0, 1.0);
        const glm::dvec2 d = ap - t * ab_[k];
        return glm::dot(d, d);
    }
    /// Index of the nearest segment (lowest index on ties), -1 if there is none.
    [[nodiscard]] int nearest(glm::dvec2 p) const {
        if (a_.empty()) return -1;
        const int px = std::clamp(static_cast<int>(std::floor((p.x - lo_.x) / cell_)), 0, nx_ - 1);
        const int py = std::clamp(static_cast<int>(std::floor((p.y - lo_.y) / cell_)), 0, ny_ - 1);
        // Distance from p to the grid's box: rings only start to count beyond it.
        const double ox = std::max({0.0, lo_.x - p.x, p.x - (lo_.x + nx_ * cell_)});
        const double oy = std::max({0.0, lo_.y - p.y, p.y - (lo_.y + ny_ * cell_)});
        const double outside = std::hypot(ox, oy);
        double best = std::numeric_limits<double>::infinity();
        int best_i = -1;
        const int rmax = std::max(nx_, ny_);
        for (int r = 0; r <= rmax; ++r) {
            for (int y = py - r; y <= py + r; ++y) {
                if (y < 0 || y >= ny_) continue;
                const bool edge_row = (y == py - r || y == py + r);
                for (int x = px - r; x <= px + r; x += (edge_row ? 1 : 2 * std::max(r, 1))) {
                    if (x < 0 || x >= nx_) continue;
                    const std::size_t c = static_cast<std::size_t>(y) * nx_ + x;
                    for (int k = start_[c]; k < start_[c + 1]; ++k) {
                        const int i = items_[static_cast<std::size_t>(k)];
                        const double d = d2(i, p);
                        if (d < best || (d == best && i < best_i)) { best = d; best_i = i; }
                    }
                }
            }
            // Cells of ring r+1 are at least r*cell (+ the outside gap) away.
            const double bound = outside + r * cell_;
            if (best_i >= 0 && best <= bound * bound) break;
        }
        return best_i;
    }

    /// Nearest segment to p (lowest index on ties) given `hint`, a segment near p (or -1: then
    /// the grid search finds one), and `margin` = (min(distance to the second nearest, the
    /// search radius) - distance to the nearest) / 2: every segment's distance is 1-Lipschitz
    /// in p, so the answer is the same, and unique, for every point closer to p than that. The
    /// candidates are those within d(p, hint) + `reach` of p (the nearest is among them); a
    /// larger reach costs more and yields larger margins.
    [[nodiscard]] int nearest_from(glm::dvec2 p, int hint, double reach, double& margin) const {
        margin = 0;
        if (a_.empty()) return -1;
        const int j = hint >= 0 ? hint : nearest(p);
        const double r = (std::sqrt(d2(j, p)) + reach) * (1 + 1e-9) + 1e-9;
        // Every segment of the cells under the disc's box, once (stamped): a segment outside
        // them is farther than r. The nearest and the second nearest over them, in one pass.
        const int x0 = cx(p.x - r), x1 = cx(p.x + r), y0 = cy(p.y - r), y1 = cy(p.y + r);
        if (++stamp_ == 0) { std::fill(seen_.begin(), seen_.end(), 0u); stamp_ = 1; }
        double best = std::numeric_limits<double>::infinity(), second = best;
        int best_i = -1;
        for (int y = y0; y <= y1; ++y) {
            const std::size_t row = static_cast<std::size_t>(y) * nx_;
            for (int k = start_[row + static_cast<std::size_t>(x0)]; k < start_[row + static_cast<std::size_t>(x1) + 1]; ++k) {
                const int i = items_[static_cast<std::size_t>(k)];
                unsigned& s = seen_[static_cast<std::size_t>(i)];
                if (s == stamp_) continue;
                s = stamp_;
                const double d = d2(i, p);
                if (d < best || (d == best && i < best_i)) { second = best; best = d; best_i = i; }
                else if (d < second) second = d;
            }
        }
        margin = 0.5 * (std::min(std::sqrt(second), r) - std::sqrt(best));
        return best_i;
    }

private:
    int cx(double x) const { return std::clamp(static_cast<int>((x - lo_.x) / cell_), 0, nx_ - 1); }
    int cy(double y) const { return std::clamp(static_cast<int>((y - lo_.y) / cell_), 0, ny_ - 1); }
    std::vector<glm::dvec2> a_, ab_;
    std::vector<double> inv_;  ///< 1/|AB|^2, 0 for a point
    double cell_;
    glm::dvec2 lo_{0, 0};
    int nx_ = 0, ny_ = 0;
    std::vector<int> start_, items_;  ///< cell c holds items_[start_[c] .. start_[c+1])
    /// nearest_from()'s per-segment stamps: scratch, so one index is not for concurrent queries.
    mutable std::vector<unsigned> seen_ = std::vector<unsigned>(a_.size(), 0u);
    mutable unsigned stamp_ = 0;
};

}  // namespace dyntex::rig_detail
