#pragma once
// WalkParams: setup data for a walking figure (method.md 4). Filled in by the walk room
// (formats/json/src/walk_json.cpp parses the shot's "walk" section, schemas/walk.schema.json).
#include <glm/vec2.hpp>
#include <optional>
#include <vector>

namespace dyntex {

/// Height of the ground along the path (slopes, stairs), method.md 4 "copes with stairs and slopes".
struct GroundProfile {
    enum class Kind { Flat, Ramp, Steps };
    Kind kind = Kind::Flat;
    /// (at, height) pairs, both m: `at` is the distance along the path from its first point.
    /// Ramp: height linear between points (constant beyond the ends). Steps: stair treads, tread i
    /// starts at points[i].at and has height points[i].height until the next tread starts
    /// (ground before the first tread has height 0).
    std::vector<glm::dvec2> points;
};

struct WalkParams {
    std::vector<glm::dvec2> path;   ///< px, drawn on the picture's ground (polyline, y down)
    double speed = 1.3;             ///< m/s mean walking speed
    double horizon_y_px = -1;       ///< px: horizon line for depth scaling; <0 = none (no scaling)
    double focal_px = 1500;         ///< px: camera focal length used with a horizon (ground-plane perspective)
    double view_elevation_deg = 15; ///< degrees: without a horizon, the (orthographic) camera looks down at
                                    ///< this angle, so 1 m of depth is ppm sin(elevation) px up the picture
    std::optional<double> vanishing_x_px;  ///< px: x of the vanishing point; default the path's first x
    double step_length_m = 0;       ///< m; 0 = from leg length and speed (Alexander 1984)
    double cadence_hz = 0;          ///< steps/s; 0 = speed / step length
    double step_width_m = 0.10;     ///< m, lateral distance between left and right footprints
    double double_support = 0.2;    ///< fraction of a step with both feet down (stance = 1.2 steps, i.e. 60 % of a gait cycle)
    double clearance_m = 0.05;      ///< m, lift of the swinging ankle above its straight path, mid-swing
    double density_kg_m3 = 1000;    ///< kg/m^3, body density (about water)
    double thickness_m = 0.20;      ///< m, body depth: link mass = region area x thickness x density
    double body_mass_kg = 0;        ///< kg; > 0 rescales the link masses to this total (overlapping
                                    ///< rectangles count twice, so region masses run high)
    double max_turn_deg = 35;       ///< degrees of heading change allowed per step
    bool cycle = false;             ///< true: output one looping gait cycle walked on the spot (straight, flat)
    GroundProfile profile;          ///< ground height along the path
};

}  // namespace dyntex
