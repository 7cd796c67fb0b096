#pragma once
// Periodic steady state of one modal coordinate (method.md 3.4, eq. 2 and eq. 5):
//   q'' + c w^2 q' + w^2 q = f(t),  f periodic with period T.
#include <array>
#include <complex>
#include <vector>

namespace dyntex {

/// Exact discretisation of eq. (2) over a step h for a force linear within the step:
///   x(t + h) = Phi x(t) + Ga f(t) + Gb (f(t + h) - f(t)) / h,  x = (q, q').
/// Exact for any stiffness and damping (over- or under-damped), hence stable for stiff modes.
class ModalStepper {
public:
    ModalStepper(double omega, double c, double h);
    void step(std::array<double, 2>& x, double f0, double f1) const;
    /// Free response only: x <- Phi x.
    void free_step(std::array<double, 2>& x) const;
    const std::array<double, 4>& phi() const { return phi_; }  ///< row-major 2x2

private:
    double h_;
    std::array<double, 4> phi_{};
    std::array<double, 2> ga_{}, gb_{};
};

/// Transfer function of eq. (2) at angular frequency wk (rad/s): Q/F = 1/(w^2 - wk^2 + i c w^2 wk).
inline std::complex<double> modal_transfer(double omega, double c, double wk) {
    // 1 / (a + i b) = (a - i b) / (a^2 + b^2), inline and without library complex division
    // (__divdc3), which was a tenth of the bake.
    const double w2 = omega * omega;
    const double a = w2 - wk * wk, b = c * w2 * wk, d = a * a + b * b;
    return {a / d, -b / d};
}

/// Superposition method (eq. 5): f holds the force at t_j = j T / n (n = f.size()), taken linear
/// between samples and periodic. Applies it for one period from rest, then sums the decaying
/// shifted copies p(t + nT) (literally for the first copies, then their geometric remainder in
/// closed form). Writes q and q' at the same times.
void superposition_periodic(double omega, double c, double period, const std::vector<double>& f,
                            std::vector<double>& q, std::vector<double>& qdot);

}  // namespace dyntex
