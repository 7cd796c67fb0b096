#pragma once
// Ground plane <-> picture, and the walking path as a smooth arc-length curve on the ground.
#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <string>
#include <vector>

#include "dyntex/core/walk_params.hpp"

namespace dyntex::walk_detail {

/// Ground-plane coordinates (X along image +x, Z depth away from the camera), metres.
/// With a horizon: a pinhole camera of focal length f (px) at height Hc = (y_ref - y_h) / ppm, so
/// that a ground point on the rig's own ground row y_ref is drawn at ppm px/m:
///   D = f Hc / (y - y_h),  X = (x - x0) D / f,   depth scale s = (y - y_h) / (y_ref - y_h).
/// Without a horizon: an orthographic camera looking down at elevation e, X = x/ppm,
/// Z = (y_ref - y) / (ppm sin e), s = 1.
struct GroundMap {
    bool perspective = false;
    double ppm = 500, y_h = 0, y_ref = 0, f = 1500, x0 = 0, hc = 1;
    double sin_e = 0.2588;

    glm::dvec2 to_ground(glm::dvec2 img) const;
    glm::dvec2 to_image(glm::dvec2 g) const;
    double scale_at(glm::dvec2 g) const;  ///< depth scale of the figure at ground point g
};

/// The drawn polyline mapped to the ground, corner-cut (Chaikin) into a smooth curve, with an
/// arc-length table. sigma = distance along the curve, m.
class GroundPath {
public:
    void build(const std::vector<glm::dvec2>& ground_points);
    double length() const { return s_.back(); }
    glm::dvec2 point(double sigma) const;
    double heading(double sigma) const;  ///< rad, unwrapped tangent angle atan2(dZ, dX)
    /// Nearest arc length to g, searched within [lo, hi]; `lateral` = signed distance (+ = left).
    double project(glm::dvec2 g, double lo, double hi, double* lateral = nullptr) const;
    /// Index of the drawn polyline point nearest to arc length sigma (for error messages).
    int drawn_index(double sigma) const;

private:
    std::vector<glm::dvec2> p_;
    std::vector<double> s_, h_;
    std::vector<double> drawn_s_;
    std::size_t seg(double sigma) const;
};

/// Ground height (m) at arc length sigma.
double profile_height(const GroundProfile& g, double sigma);

}  // namespace dyntex::walk_detail
