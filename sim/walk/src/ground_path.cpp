#include "ground_path.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace dyntex::walk_detail {

glm::dvec2 GroundMap::to_ground(glm::dvec2 img) const {
    if (!perspective) return {img.x / ppm, (y_ref - img.y) / (ppm * sin_e)};
    const double d = f * hc / (img.y - y_h);
    return {(img.x - x0) * d / f, d};
}

glm::dvec2 GroundMap::to_image(glm::dvec2 g) const {
    if (!perspective) return {g.x * ppm, y_ref - g.y * ppm * sin_e};
    return {x0 + f * g.x / g.y, y_h + f * hc / g.y};
}

double GroundMap::scale_at(glm::dvec2 g) const {
    if (!perspective) return 1.0;
    return (to_image(g).y - y_h) / (y_ref - y_h);
}

void GroundPath::build(const std::vector<glm::dvec2>& pts) {
    // Chaikin corner cutting, end points kept: converges to a quadratic B-spline, tangent-continuous.
    std::vector<glm::dvec2> c = pts;
    for (int it = 0; it < 5 && c.size() > 2; ++it) {
        std::vector<glm::dvec2> n{c.front()};
        for (std::size_t i = 0; i + 1 < c.size(); ++i) {
            const glm::dvec2 a = c[i], b = c[i + 1];
            if (i > 0) n.push_back(0.75 * a + 0.25 * b);
            if (i + 2 < c.size()) n.push_back(0.25 * a + 0.75 * b);
        }
        n.push_back(c.back());
        c = std::move(n);
    }
    p_.clear();
    for (const auto& q : c)
        if (p_.empty() || glm::length(q - p_.back()) > 1e-9) p_.push_back(q);
    s_.assign(p_.size(), 0.0);
    for (std::size_t i = 1; i < p_.size(); ++i) s_[i] = s_[i - 1] + glm::length(p_[i] - p_[i - 1]);
    // Heading per vertex: average of the adjacent segment directions, unwrapped.
    h_.assign(p_.size(), 0.0);
    std::vector<double> segh(p_.size() > 1 ? p_.size() - 1 : 1, 0.0);
    for (std::size_t i = 0; i + 1 < p_.size(); ++i) {
        const glm::dvec2 d = p_[i + 1] - p_[i];
        segh[i] = std::atan2(d.y, d.x);
        if (i > 0) {
            while (segh[i] - segh[i - 1] > std::numbers::pi) segh[i] -= 2 * std::numbers::pi;
            while (segh[i] - segh[i - 1] < -std::numbers::pi) segh[i] += 2 * std::numbers::pi;
        }
    }
    for (std::size_t i = 0; i < p_.size(); ++i) {
        if (i == 0) h_[i] = segh[0];
        else if (i + 1 == p_.size()) h_[i] = segh[i - 1];
        else h_[i] = 0.5 * (segh[i - 1] + segh[i]);
    }
    // Arc length of each drawn point (nearest smoothed vertex).
    drawn_s_.clear();
    for (const auto& q : pts) {
        std::size_t best = 0;
        for (std::size_t i = 0; i < p_.size(); ++i)
            if (glm::length(p_[i] - q) < glm::length(p_[best] - q)) best = i;
        drawn_s_.push_back(s_[best]);
    }
}

std::size_t GroundPath::seg(double sigma) const {
    auto it = std::upper_bound(s_.begin(), s_.end(), sigma);
    std::size_t i = it == s_.begin() ? 0 : static_cast<std::size_t>(it - s_.begin()) - 1;
    return std::min(i, p_.size() - 2);
}

glm::dvec2 GroundPath::point(double sigma) const {
    const std::size_t i = seg(sigma);
    const double u = (sigma - s_[i]) / (s_[i + 1] - s_[i]);
    return p_[i] + u * (p_[i + 1] - p_[i]);
}

double GroundPath::heading(double sigma) const {
    const std::size_t i = seg(sigma);
    const double u = std::clamp((sigma - s_[i]) / (s_[i + 1] - s_[i]), 0.0, 1.0);
    return h_[i] + u * (h_[i + 1] - h_[i]);
}

double GroundPath::project(glm::dvec2 g, double lo, double hi, double* lateral) const {
    const std::size_t a = seg(std::max(lo, 0.0)), b = seg(std::min(hi, length()));
    double best_d = 1e300, best_s = lo;
    for (std::size_t i = a; i <= b; ++i) {
        const glm::dvec2 d = p_[i + 1] - p_[i];
        const double u = std::clamp(glm::dot(g - p_[i], d) / glm::dot(d, d), 0.0, 1.0);
        const double dist = glm::length(g - (p_[i] + u * d));
        if (dist < best_d) { best_d = dist; best_s = s_[i] + u * (s_[i + 1] - s_[i]); }
    }
    if (lateral) {
        // left normal of heading h is (sin h, -cos h): towards the camera for a walker facing +X
        const double h = heading(best_s);
        *lateral = glm::dot(g - point(best_s), glm::dvec2(std::sin(h), -std::cos(h)));
    }
    return best_s;
}

int GroundPath::drawn_index(double sigma) const {
    int best = 0;
    for (std::size_t i = 0; i < drawn_s_.size(); ++i)
        if (std::abs(drawn_s_[i] - sigma) < std::abs(drawn_s_[best] - sigma)) best = static_cast<int>(i);
    return best;
}

double profile_height(const GroundProfile& g, double sigma) {
    if (g.kind == GroundProfile::Kind::Flat || g.points.empty()) return 0.0;
    const auto& p = g.points;
    if (g.kind == GroundProfile::Kind::Steps) {
        double h = 0;
        for (const auto& q : p)
            if (sigma >= q.x) h = q.y;
        return h;
    }
    if (sigma <= p.front().x) return p.front().y;
    for (std::size_t i = 0; i + 1 < p.size(); ++i)
        if (sigma <= p[i + 1].x) return p[i].y + (p[i + 1].y - p[i].y) * (sigma - p[i].x) / (p[i + 1].x - p[i].x);
    return p.back().y;
}

}  // namespace dyntex::walk_detail
