#pragma once
// Plant dynamics (method.md 3): rig + wind -> branches -> modal beams -> periodic steady state
// -> length-preserving pose -> Fourier-compressed Motion.
#include <vector>

#include "dyntex/core/motion.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/core/wind_params.hpp"
#include "dyntex/plant/branches.hpp"

namespace dyntex {

/// What the baked channels store per bone.
enum class MotionChannels {
    World,   ///< bone_angle: each bone's world angle
    Parent,  ///< bone_local_angle relative to the (reconstructed) bone it hangs on (RigData::parent_bone)
};

struct PlantOptions {
    PeriodicSolver solver = PeriodicSolver::Spectral;
    bool base_inertia = true;   ///< parent's base acceleration as an inertial load on children
    double error_px = 0.05;     ///< px: every node of the compressed loop within this of the exact one
                                ///< (quantisation and truncation, measured at every solver sample)
    int threads = 0;            ///< 0 = all cores; results do not depend on it
    int time_samples = 0;       ///< samples per period; 0 = auto (frames, and enough for the wind)
    MotionChannels channels = MotionChannels::Parent;
};

/// Tip deflection (share of the branch's length) beyond which the linear, small-deflection beam
/// (method.md 3.1) no longer describes a branch: its length-preserving pose folds instead of
/// bending (the tip turns by atan(v/l) per bone, and a child inherits every fold above it).
constexpr double kLinearSwayLimit = 0.5;

/// A group with branches that sway beyond kLinearSwayLimit, and the worst of them.
struct OverSway {
    int group = -1;           ///< index into RigData::groups
    int branches = 0;         ///< how many of its branches
    int group_branches = 0;   ///< of how many
    int first_bone = -1;      ///< the worst branch's first bone
    double length_px = 0;     ///< its length
    double peak = 0;          ///< its max_t |v(L, t)| / L
};

/// The groups whose branches sway beyond kLinearSwayLimit (PlantLoop::peak_sway per branch).
std::vector<OverSway> over_sway(const RigData& rig, const std::vector<Branch>& branches,
                                const std::vector<double>& peak_sway);

struct PlantReport {
    int branches = 0;
    int bones = 0;
    double max_error_px = 0;      ///< px, achieved, measured by evaluating the compressed motion
    double compression_ratio = 0; ///< numbers in per-frame node positions / numbers in the channels
                                  ///< (as floats; the packed motion file's byte ratio is larger, see
                                  ///< write_motion)
    int harmonics_kept = 0;       ///< total over all channels
    double seconds = 0;           ///< s, wall time of the bake
    int time_samples = 0;         ///< samples per period used
    double wind_seconds = 0;      ///< s, of which sampling the wind and drag
    std::vector<OverSway> over_sway;  ///< groups swaying beyond the linear beam's range
    double max_tip_sway = 0;          ///< the largest max_t |v(L, t)| / L of any branch
    int max_tip_sway_group = -1;      ///< its group
};

/// Shared physical constants of a group (eqs 10-12), from its kinematic parameters on its
/// representative branch of length l (m).
struct GroupConstants {
    double stiffness = 0;    ///< m^4/s^2: EI/(rho A) = (2 pi f0)^2 l^4 / (beta_1 L)^4       (10)
    double drag = 0;         ///< m^2/kg: C_d/(rho A): static mode-1 tip = A0 l under the reference
                             ///< wind, normal to the branch and uniform along it            (11)
    double damping_c = 0;    ///< s: c = 2 / (tau0 (2 pi f0)^2)                               (12)
    int representative_branch = -1;
    double representative_length_m = 0;  ///< m
};

/// The branch (index into `branches`) whose f0, tau0 and A0 a group's are: the one holding the
/// group's representative_bone, else the group's longest branch; -1 when the group has none.
int representative_branch(const RigData& rig, const std::vector<Branch>& branches, int group);

/// reference_speed: m/s (the wind whose drag gives A0); air_density: kg/m^3.
std::vector<GroupConstants> group_constants(const RigData& rig, const std::vector<Branch>& branches,
                                            double pixels_per_metre, double reference_speed, double air_density);

/// Per branch its EI/(rho A) (m^4/s^2). A group without thickness_from_image: the group's
/// constant (eq. 10, the paper: I/A folded in). With it (method.md 3.2; I/A ∝ w^2 for a round
/// section): constant × (w_branch / w_representative)^2, w = the branch's length-weighted mean of
/// RigData::bone_width_px over its bones with a width > 0. Errors when the flag is on and the
/// widths are missing (not measured, wrong count) or a branch of the group has none.
Result<std::vector<double>> branch_stiffness(const RigData& rig, const std::vector<Branch>& branches,
                                             const std::vector<GroupConstants>& constants);

/// The reference wind speed of A0: the shot's mean wind speed, or 1 m/s when that is 0.
double reference_wind_speed(const WindParams& wind);

/// Samples per period chosen when PlantOptions::time_samples is 0.
int auto_time_samples(const WindParams& wind, double period_s, double fps);

/// The uncompressed loop: per bone its world angle (rad) at t_j = j T / n_times.
struct PlantLoop {
    int n_times = 0;
    std::vector<double> bone_angle;  ///< [b * n_times + j]
    /// Per branch (extract_branches order): the linear beam's largest tip deflection over the
    /// loop as a share of its length, max_t |v(L, t)| / L (before the length-preserving pose).
    std::vector<double> peak_sway;
};

/// Solves the periodic steady state of the whole rig for a given drag (eq. 4 without C_d,
/// N/m^2, [b * n_times + j], e.g. from bone_drag_per_cd).
Result<PlantLoop> solve_plant_loop(const RigData& rig, const std::vector<double>& drag_per_cd, int n_times,
                                   double period_s, double pixels_per_metre, double reference_speed,
                                   double air_density, const PlantOptions& opt);

/// Per bone the bone its channel is relative to (-1: a world bone_angle channel).
std::vector<int> channel_references(const RigData& rig, MotionChannels mode);

/// Numbers a channel stores: 1 + 2 K for a Fourier series (+ 1 for a local channel's parent).
long channel_numbers(const Channel& c);

/// Fourier-compresses a loop into quantised channels (Channel::step > 0; bone_local_angle
/// relative to the parent bone's reconstructed angle, or bone_angle) within opt.error_px of it
/// at every node and every loop sample, measured by evaluating the stored coefficients.
Motion compress_plant_loop(const RigData& rig, const PlantLoop& loop, double period_s, double fps,
                           const PlantOptions& opt, PlantReport* report);

/// solve_plant_loop + compress_plant_loop.
Result<Motion> bake_plant_from_drag(const RigData& rig, const std::vector<double>& drag_per_cd, int n_times,
                                    double period_s, double fps, double pixels_per_metre, double reference_speed,
                                    double air_density, const PlantOptions& opt, PlantReport* report = nullptr);

/// The entry point: wind field -> drag -> periodic solve -> compressed Motion (source "plant").
Result<Motion> bake_plant(const RigData& rig, const WindParams& wind, double period_s, double fps,
                          double pixels_per_metre, const PlantOptions& opt, PlantReport* report = nullptr);

}  // namespace dyntex
