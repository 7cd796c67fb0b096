#pragma once
// Synthetic layers for the rig tests: round-capped strokes drawn with exact coverage tests.
#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <vector>

#include "dyntex/core/image.hpp"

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

}  // namespace dyntex::test
