#include "art.hpp"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

namespace dyntex::examples {

Rgb mix(const Rgb& a, const Rgb& b, double t) {
    return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t};
}
Rgb scale(const Rgb& a, double k) { return {a.r * k, a.g * k, a.b * k}; }

void Raster::blend(int x, int y, const Rgb& c, double a) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_ || a <= 0) return;
    float* d = at(x, y);
    const auto k = static_cast<float>(1 - a);
    // Premultiplied "over": C = a*c + (1-a)*C_below.
    d[0] = static_cast<float>(a * std::clamp(c.r, 0.0, 1.0)) + k * d[0];
    d[1] = static_cast<float>(a * std::clamp(c.g, 0.0, 1.0)) + k * d[1];
    d[2] = static_cast<float>(a * std::clamp(c.b, 0.0, 1.0)) + k * d[2];
    d[3] = static_cast<float>(a) + k * d[3];
}

void Raster::stroke(const std::vector<StrokePoint>& pts, const StrokeStyle& style) {
    if (pts.size() < 2) return;
    double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
    for (const StrokePoint& s : pts) {
        x0 = std::min(x0, s.p.x - s.r - 2); y0 = std::min(y0, s.p.y - s.r - 2);
        x1 = std::max(x1, s.p.x + s.r + 2); y1 = std::max(y1, s.p.y + s.r + 2);
    }
    const int bx0 = std::max(0, static_cast<int>(std::floor(x0))), by0 = std::max(0, static_cast<int>(std::floor(y0)));
    const int bx1 = std::min(w_ - 1, static_cast<int>(std::ceil(x1))), by1 = std::min(h_ - 1, static_cast<int>(std::ceil(y1)));
    if (bx1 < bx0 || by1 < by0) return;
    const int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
    struct Cell { double cov = 0, t = 0, across = 0, to_node = 1e30, side = 0; };
    std::vector<Cell> cells(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh));

    std::vector<double> arc(pts.size(), 0.0);
    for (std::size_t i = 1; i < pts.size(); ++i) arc[i] = arc[i - 1] + glm::length(pts[i].p - pts[i - 1].p);
    const double total = std::max(arc.back(), 1e-9);

    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
        const StrokePoint& a = pts[i];
        const StrokePoint& b = pts[i + 1];
        const glm::dvec2 d = b.p - a.p;
        const double len2 = std::max(glm::dot(d, d), 1e-12), len = std::sqrt(len2);
        const double rmax = std::max(a.r, b.r) + 2;
        const int sx0 = std::max(bx0, static_cast<int>(std::floor(std::min(a.p.x, b.p.x) - rmax)));
        const int sx1 = std::min(bx1, static_cast<int>(std::ceil(std::max(a.p.x, b.p.x) + rmax)));
        const int sy0 = std::max(by0, static_cast<int>(std::floor(std::min(a.p.y, b.p.y) - rmax)));
        const int sy1 = std::min(by1, static_cast<int>(std::ceil(std::max(a.p.y, b.p.y) + rmax)));
        const bool inner_start = i > 0, inner_end = i + 2 < pts.size();
        for (int y = sy0; y <= sy1; ++y)
            for (int x = sx0; x <= sx1; ++x) {
                const glm::dvec2 q(x + 0.5, y + 0.5);
                const double t = std::clamp(glm::dot(q - a.p, d) / len2, 0.0, 1.0);
                const glm::dvec2 c = a.p + t * d;
                const double r = a.r + t * (b.r - a.r);
                const double dist = glm::length(q - c);
                const double cov = std::clamp(r - dist + 0.5, 0.0, 1.0);
                Cell& cell = cells[static_cast<std::size_t>(y - by0) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(x - bx0)];
                if (cov <= cell.cov) continue;
                cell.cov = cov;
                cell.t = (arc[i] + t * len) / total;
                cell.across = std::min(dist / std::max(r, 1e-9), 1.0);
                cell.to_node = std::min(inner_start ? t * len : 1e30, inner_end ? (1 - t) * len : 1e30);
                cell.side = d.x * (q.y - a.p.y) - d.y * (q.x - a.p.x) > 0 ? 1.0 : -1.0;
            }
    }
    for (int y = by0; y <= by1; ++y)
        for (int x = bx0; x <= bx1; ++x) {
            const Cell& cell = cells[static_cast<std::size_t>(y - by0) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(x - bx0)];
            if (cell.cov <= 0) continue;
            double k = 1 - style.edge_darken * cell.across * cell.across;
            if (style.ring_px > 0 && cell.to_node < style.ring_px) k *= 1 - style.ring_darken * (1 - cell.to_node / style.ring_px);
            if (style.highlight > 0 && cell.side > 0 && cell.across > 0.15 && cell.across < 0.6) k *= 1 + style.highlight;
            blend(x, y, scale(mix(style.start, style.end, cell.t), k), cell.cov);
        }
}

void Raster::background(const Rgb& top, const Rgb& horizon, const Rgb& ground_top, const Rgb& ground_bottom, int horizon_y) {
    for (int y = 0; y < h_; ++y) {
        const Rgb c = y < horizon_y ? mix(top, horizon, static_cast<double>(y) / std::max(1, horizon_y))
                                    : mix(ground_top, ground_bottom, static_cast<double>(y - horizon_y) / std::max(1, h_ - horizon_y));
        for (int x = 0; x < w_; ++x) {
            float* d = at(x, y);
            d[0] = static_cast<float>(c.r); d[1] = static_cast<float>(c.g); d[2] = static_cast<float>(c.b); d[3] = 1.0f;
        }
    }
}

PsdLayer Raster::to_layer(const std::string& name) const {
    auto q = [](double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v * 255.0), 0L, 255L)); };
    int x0 = w_, y0 = h_, x1 = -1, y1 = -1;
    for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x)
            if (q(at(x, y)[3]) > 0) { x0 = std::min(x0, x); x1 = std::max(x1, x); y0 = std::min(y0, y); y1 = std::max(y1, y); }
    PsdLayer l;
    l.name = name;
    if (x1 < 0) return l;  // empty layer
    l.x = x0; l.y = y0; l.width = x1 - x0 + 1; l.height = y1 - y0 + 1;
    l.rgba.resize(static_cast<std::size_t>(l.width) * static_cast<std::size_t>(l.height) * 4);
    for (int y = 0; y < l.height; ++y)
        for (int x = 0; x < l.width; ++x) {
            const float* s = at(x0 + x, y0 + y);
            std::uint8_t* d = &l.rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(l.width) + static_cast<std::size_t>(x)) * 4];
            const std::uint8_t a = q(s[3]);
            d[3] = a;
            for (int c = 0; c < 3; ++c) d[c] = a ? q(s[c] / s[3]) : 0;  // straight colour
        }
    return l;
}

int add_node(RigData& rig, const std::string& name, glm::dvec2 pos, bool fixed) {
    Node n;
    n.name = name;
    n.pos = {std::round(pos.x * 100) / 100, std::round(pos.y * 100) / 100};
    n.fixed = fixed;
    rig.nodes.push_back(n);
    return static_cast<int>(rig.nodes.size()) - 1;
}

int add_bone(RigData& rig, const std::string& name, int from, int to, int group, int layer) {
    Bone b;
    b.name = name;
    b.from = from;
    b.to = to;
    b.group = group;
    b.layer = layer;
    rig.bones.push_back(b);
    return static_cast<int>(rig.bones.size()) - 1;
}

}  // namespace dyntex::examples
