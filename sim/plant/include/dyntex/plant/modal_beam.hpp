#pragma once
// ModalBeam: a uniform clamped-free Euler-Bernoulli beam described by its first modes
// (method.md 3.1, eqs 1-3). Lengths in metres; the beam coordinate x runs 0 (clamp) .. L (tip).
#include <vector>

namespace dyntex {

/// Exact beta_r L of a clamped-free beam (root of cos(b) cosh(b) = -1), r = 1, 2, ...
double clamped_free_beta_l(int r);

class ModalBeam {
public:
    /// length_m: m; stiffness: EI/(rho A) in m^4/s^2 (I/A folded in, eq. 10); damping_c: s,
    /// the stiffness-proportional constant c of eq. 2.
    ModalBeam(double length_m, double stiffness, double damping_c, int modes);

    int modes() const { return static_cast<int>(beta_l_.size()); }
    double length() const { return length_; }     ///< m
    double damping() const { return c_; }         ///< s
    double beta_l(int r) const { return beta_l_[static_cast<std::size_t>(r)]; }  ///< r = 0-based
    /// rad/s. Eq. (3, corrected): omega_r = (beta_r L)^2 sqrt(EI / (rho A L^4)).
    double omega(int r) const { return omega_[static_cast<std::size_t>(r)]; }

    /// V_r(x) = cosh bx - cos bx - sigma (sinh bx - sin bx), evaluated without the cancellation
    /// of the large cosh/sinh terms. With this form int V^2 dx = L, |V(L)| = 2.
    double shape(int r, double x) const;
    /// dV_r/dx (1/m).
    double slope(int r, double x) const;
    /// (1/L) int_a^b V_r(x) dx: participation K_r of a unit load per unit mass on [a, b]
    /// (method.md 3.1: K_r = int V_r f^ dx / (rho A L), rho A folded in).
    double participation(int r, double a, double b) const;
    /// (1/L) int_a^b (x - a) V_r(x) dx: participation of a load growing linearly from a.
    double moment_participation(int r, double a, double b) const;

private:
    double length_, stiffness_, c_;
    std::vector<double> beta_l_, sigma_, omega_;
    // Antiderivatives of V_r (times beta) for the closed-form participations.
    double w1(int r, double x) const;
    double w2(int r, double x) const;
};

}  // namespace dyntex
