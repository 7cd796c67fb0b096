#pragma once
// Rig test helpers: synthetic layers (round-capped strokes drawn with exact coverage tests) and
// the rasterised card-mesh contract check (also used by the tool tests on the bundled examples).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <vector>

#include "dyntex/core/card_mesh.hpp"
#include "dyntex/core/image.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/rig/regions.hpp"

namespace dyntex::test {

struct Stroke {
    glm::dvec2 a, b;  // canvas px
    double radius;    // px
};

inline double seg_dist(glm::dvec2 p, glm::dvec2 a, glm::dvec2 b) {
    const glm::dvec2 ab = b - a;
    double t = glm::dot(p - a, ab) / glm::dot(ab, ab);
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    return glm::length(p - (a + t * ab));
}

/// A layer of w x h at canvas offset (x, y) with opaque white where a pixel centre is within a
/// stroke's radius.
inline Layer draw_layer(const std::string& name, int w, int h, const std::vector<Stroke>& strokes, int ox = 0, int oy = 0) {
    Layer L;
    L.name = name;
    L.x = ox;
    L.y = oy;
    L.image.width = w;
    L.image.height = h;
    L.image.pixels.assign(static_cast<std::size_t>(w) * h * 4, 0.0f);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const glm::dvec2 p(ox + x + 0.5, oy + y + 0.5);
            for (const Stroke& s : strokes)
                if (seg_dist(p, s.a, s.b) < s.radius) {
                    float* px = L.image.at(x, y);
                    px[0] = px[1] = px[2] = px[3] = 1.0f;
                    break;
                }
        }
    return L;
}

/// Per pixel of the layer image: how many rest triangles strictly contain the point
/// (x + 0.5 + 0.0123, y + 0.5 + 0.0371) (generic, so never on a grid edge or cell diagonal).
inline std::vector<int> rest_coverage_counts(const CardMesh& m, const Layer& L) {
    const int w = L.image.width, h = L.image.height;
    std::vector<int> count(static_cast<std::size_t>(w) * h, 0);
    for (const auto& t : m.triangles) {
        const glm::dvec2 a = m.vertices[t[0]].rest, b = m.vertices[t[1]].rest, c = m.vertices[t[2]].rest;
        const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if (area == 0) continue;
        const int x0 = std::max(0, int(std::floor(std::min({a.x, b.x, c.x}) - L.x)) - 1);
        const int x1 = std::min(w - 1, int(std::ceil(std::max({a.x, b.x, c.x}) - L.x)));
        const int y0 = std::max(0, int(std::floor(std::min({a.y, b.y, c.y}) - L.y)) - 1);
        const int y1 = std::min(h - 1, int(std::ceil(std::max({a.y, b.y, c.y}) - L.y)));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const glm::dvec2 p(L.x + x + 0.5 + 0.0123, L.y + y + 0.5 + 0.0371);
                const double l0 = ((b.x - p.x) * (c.y - p.y) - (b.y - p.y) * (c.x - p.x)) / area;
                const double l1 = ((c.x - p.x) * (a.y - p.y) - (c.y - p.y) * (a.x - p.x)) / area;
                const double l2 = 1 - l0 - l1;
                if (l0 > 0 && l1 > 0 && l2 > 0) ++count[static_cast<std::size_t>(y) * w + x];
            }
    }
    return count;
}

/// Checks the contract of CardMesh against its layer: every opaque pixel centre of the layer lies
/// in some triangle at rest, and the texture coordinate interpolated there is that pixel's own
/// (so the rest pose reproduces the layer exactly); weights normalised.
inline void check_cards(const CardSet& cards, const LayerStack& st, const RigData& rig) {
    for (const CardMesh& m : cards.meshes) {
        const Layer& L = st.layers[m.layer];
        const int w = L.image.width, h = L.image.height;
        std::vector<int> covered(static_cast<std::size_t>(w) * h, 0);
        for (const auto& t : m.triangles) {
            const glm::dvec2 a = m.vertices[t[0]].rest, b = m.vertices[t[1]].rest, c = m.vertices[t[2]].rest;
            const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
            ASSERT_NE(area, 0.0);
            const int x0 = std::max(0, int(std::floor(std::min({a.x, b.x, c.x}) - L.x)));
            const int x1 = std::min(w - 1, int(std::ceil(std::max({a.x, b.x, c.x}) - L.x)));
            const int y0 = std::max(0, int(std::floor(std::min({a.y, b.y, c.y}) - L.y)));
            const int y1 = std::min(h - 1, int(std::ceil(std::max({a.y, b.y, c.y}) - L.y)));
            for (int y = y0; y <= y1; ++y)
                for (int x = x0; x <= x1; ++x) {
                    const glm::dvec2 p(L.x + x + 0.5, L.y + y + 0.5);
                    // Barycentric weights of a, b, c (signed sub-triangle areas).
                    const double l0 = ((b.x - p.x) * (c.y - p.y) - (b.y - p.y) * (c.x - p.x)) / area;
                    const double l1 = ((c.x - p.x) * (a.y - p.y) - (c.y - p.y) * (a.x - p.x)) / area;
                    const double l2 = 1 - l0 - l1;
                    if (l0 < -1e-12 || l1 < -1e-12 || l2 < -1e-12) continue;
                    covered[static_cast<std::size_t>(y) * w + x] = 1;
                    const glm::dvec2 uv = l0 * m.vertices[t[0]].uv + l1 * m.vertices[t[1]].uv + l2 * m.vertices[t[2]].uv;
                    EXPECT_NEAR(uv.x * w, x + 0.5, 1e-9);
                    EXPECT_NEAR(uv.y * h, y + 0.5, 1e-9);
                }
        }
        long missing = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                if (L.image.alpha(x, y) > 1.0f / 255 && !covered[static_cast<std::size_t>(y) * w + x]) ++missing;
        EXPECT_EQ(missing, 0) << "layer " << L.name;
        // Drawn exactly once: a point near each pixel centre, off every grid line and cell
        // diagonal, lies strictly inside exactly one rest triangle (split copies of a vertex
        // coincide at rest, so they must not make cells overlap).
        const std::vector<int> once = rest_coverage_counts(m, L);
        long twice = 0, none = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const int c = once[static_cast<std::size_t>(y) * w + x];
                if (c > 1) ++twice;
                if (c == 0 && L.image.alpha(x, y) > 1.0f / 255) ++none;
            }
        EXPECT_EQ(twice, 0) << "layer " << L.name;
        EXPECT_EQ(none, 0) << "layer " << L.name;
        const bool stat = mesh_is_static(m);
        for (const CardVertex& v : m.vertices) {
            EXPECT_GE(v.uv.x, 0.0);
            EXPECT_LE(v.uv.x, 1.0);
            EXPECT_GE(v.uv.y, 0.0);
            EXPECT_LE(v.uv.y, 1.0);
            float s = 0;
            for (int k = 0; k < kMaxInfluences; ++k) {
                s += v.weights[k];
                EXPECT_GE(v.weights[k], 0.0f);
                EXPECT_LT(v.bones[k], static_cast<int>(rig.bones.size()));
                EXPECT_GE(v.bones[k], 0);
            }
            if (!stat) {
                EXPECT_NEAR(s, 1.0f, 1e-6f);
            }
        }
    }
}

}  // namespace dyntex::test
