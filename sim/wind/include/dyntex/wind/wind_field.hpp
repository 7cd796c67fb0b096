#pragma once
// WindField: the wind U(x, t) over the image plane (method.md 3.3), exactly periodic in time
// with the loop period T, and the drag it puts on the rig's bones (eq. 4).
//
// Stochastic: U = mean + zero-mean Gaussian field, synthesised by the Fourier method with only
// harmonics k/T of the loop (so U(x, t + T) = U(x, t)), a temporal spectrum (Kaimal-like or
// band-limited), a spatial correlation length and a gust direction spread.
// Harmonic: a mean plus given sinusoids (k/T, amplitude, phase, direction), uniform or travelling.
// Evaluation costs scale with the number of points asked for, never with the picture's size.
#include <glm/vec2.hpp>
#include <memory>
#include <utility>
#include <vector>

#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/core/wind_params.hpp"

namespace dyntex {

class WindField {
public:
    /// Validates p (speeds >= 0, period > 0, frequencies sensible...) and builds the field.
    /// period_s: s, loop length T; pixels_per_metre: px/m, the picture's scale.
    static Result<WindField> make(const WindParams& p, double period_s, double pixels_per_metre);

    /// m/s, image axes (y down), at point p_px (px) and time t (s); exactly periodic in t.
    [[nodiscard]] glm::dvec2 velocity(glm::dvec2 p_px, double t) const;

    /// out[j * points_px.size() + i] = velocity(points_px[i], t_j), t_j = j * period / n_times,
    /// j = 0..n_times-1 (an inverse FFT over time per point).
    void sample_uniform(const std::vector<glm::dvec2>& points_px, int n_times,
                        std::vector<glm::dvec2>& out) const;

    /// s, loop period T.
    [[nodiscard]] double period() const;

    struct Impl;

private:
    explicit WindField(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
    std::shared_ptr<const Impl> impl_;
};

/// Drag, eq. (4) without C_d, per bone b and time j = 0..n_times-1 (t_j = j T / n_times):
/// q = 1/2 rho_a U_n |U_n| (N/m^2; times C_d and width gives N/m), U_n = U . n_b at the bone's
/// midpoint, n_b = (-d.y, d.x), d the bone's unit rest direction (rest pose).
/// air_density: kg/m^3. Result index [b * n_times + j].
std::vector<double> bone_drag_per_cd(const WindField& w, const RigData& rig, int n_times,
                                     double air_density);

}  // namespace dyntex
