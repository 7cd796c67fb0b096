#pragma once
// A walking figure from a drawn path by the ground-reaction-force (WWWalk) model, method.md 4.
// No I/O: the shot loader fills WalkParams, `dyntex bake` calls simulate_walk().
//
// World frame used inside (metres): X along image +x on the ground, Z depth (towards the
// horizon), Y up. The picture shows the figure as a flat card seen from its left side; when the
// walker heads towards image -x the card mirrors (RootMirror = -1) about the root node "hip".
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <string>
#include <vector>

#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/core/walk_params.hpp"

namespace dyntex {

/// One footfall (a stance phase of one foot).
struct Footstep {
    int foot = 0;                 ///< 0 = left, 1 = right
    double t_land = 0;            ///< s, heel strike
    double t_off = 0;             ///< s, toe off
    glm::dvec2 image_px{0, 0};    ///< px, where the foot is planted in the picture (ankle on the ground)
    glm::dvec3 world_m{0, 0, 0};  ///< m, footprint on the ground (X, Y = tread height, Z)
    double heading_rad = 0;       ///< rad, body heading at landing (ground plane, from +X towards +Z)
    double path_heading_rad = 0;  ///< rad, the path's tangent heading there
    double distance_m = 0;        ///< m, footprint distance along the (smoothed) path
    glm::dvec3 com_m{0, 0, 0};    ///< m, COM at landing
    double com_lateral_m = 0;     ///< m, signed sideways distance of the COM from the path at landing
    int iterations = 0;           ///< Newton iterations its step needed
    double com_error_m = 0;       ///< m, COM miss of the boundary condition after iterating
    double floor_torque_nm = 0;   ///< N m, peak floor torque about the vertical that turns the body this step
};

/// Ground reaction force of both feet at one instant, world frame (N); zero off the ground.
struct GrfSample {
    double t = 0;                   ///< s
    glm::dvec3 left_n{0, 0, 0};     ///< N
    glm::dvec3 right_n{0, 0, 0};    ///< N
    glm::dvec3 com_m{0, 0, 0};      ///< m, COM position
};

struct WalkReport {
    std::vector<Footstep> footsteps;
    std::vector<GrfSample> grf;
    int max_iterations = 0;       ///< worst per-step Newton iteration count
    double max_com_error_m = 0;   ///< m, worst COM miss of a landing boundary condition
    double seconds = 0;           ///< s of walk simulated
    double body_mass_kg = 0;      ///< kg, total mass from the rig's regions
    double body_height_m = 0;     ///< m, from the rig
    double step_length_m = 0;     ///< m, used
    double cadence_hz = 0;        ///< steps per second, used
};

/// Mass properties of one rig bone (a rigid link), from its rectangle region (method.md 4).
struct LinkMass {
    double mass_kg = 0;       ///< kg = area x density x thickness
    double inertia_kgm2 = 0;  ///< kg m^2 about the link's centre, in the picture plane
    glm::dvec2 centre_px{0, 0};  ///< px, rest-pose centre of the rectangle
};

/// Per bone mass, inertia and centre. Bones without a rect get a strip 0.05 m wide.
std::vector<LinkMass> link_masses(const RigData& rig, const WalkParams& walk, double pixels_per_metre);

/// Default step length (m) and cadence (steps/s) for a leg length (m, hip height) and speed
/// (m/s): Alexander (1984), stride/leg = 2.3 (v^2 / (g leg))^0.3.
void default_step(double leg_length_m, double speed_mps, double& step_length_m, double& cadence_hz);

/// Unit-strength GRF shapes (eqs 7-9) at phase u = t / T_stance in [0, 1], in body weights when
/// the strength is 1: x fore-aft, y vertical, z lateral (medial positive).
glm::dvec3 grf_shape(double u);

/// Simulates the walk along walk.path and returns the motion of `rig` (which must use the
/// person rig names of formats.md). A path it cannot follow (step longer than the leg allows,
/// turn too sharp, missing bones) returns an Error naming the place on the path.
Result<Motion> simulate_walk(const RigData& rig, const WalkParams& walk, double pixels_per_metre, double fps,
                             WalkReport* report = nullptr);

}  // namespace dyntex
