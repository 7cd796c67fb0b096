#pragma once
// WalkParams: setup data for a walking figure (method.md 4). Filled in by the walk room.
#include <glm/vec2.hpp>
#include <vector>

namespace dyntex {

struct WalkParams {
    std::vector<glm::dvec2> path;   ///< px, drawn on the picture's ground
    double speed = 1.3;             ///< m/s mean walking speed
    double horizon_y_px = -1;       ///< px: horizon line for depth scaling; <0 = none (no scaling)
};

}  // namespace dyntex
