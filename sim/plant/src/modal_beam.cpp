#include "dyntex/plant/modal_beam.hpp"

#include <cmath>
#include <numbers>

namespace dyntex {

double clamped_free_beta_l(int r) {
    // Newton on f(b) = cos b + 1/cosh b, which vanishes exactly where cos b cosh b = -1 and stays
    // O(1) for large b (the product form would not).
    double b = r == 1 ? 1.8751 : r == 2 ? 4.6941 : (r - 0.5) * std::numbers::pi;
    for (int it = 0; it < 50; ++it) {
        const double f = std::cos(b) + 1.0 / std::cosh(b);
        const double df = -std::sin(b) - std::tanh(b) / std::cosh(b);
        const double step = f / df;
        b -= step;
        if (std::abs(step) < 1e-15 * b) break;
    }
    return b;
}

ModalBeam::ModalBeam(double length_m, double stiffness, double damping_c, int modes)
    : length_(length_m), stiffness_(stiffness), c_(damping_c) {
    for (int r = 1; r <= modes; ++r) {
        const double bl = clamped_free_beta_l(r);
        beta_l_.push_back(bl);
        // 1 - sigma without cancellation: (sin B - cos B - e^-B) / (sinh B + sin B).
        const double one_minus_sigma = (std::sin(bl) - std::cos(bl) - std::exp(-bl)) / (std::sinh(bl) + std::sin(bl));
        sigma_.push_back(1.0 - one_minus_sigma);
        // eq. (3, corrected): omega_r = (beta_r L)^2 sqrt(EI / (rho A L^4))
        omega_.push_back(bl * bl * std::sqrt(stiffness_ / std::pow(length_, 4)));
    }
}

namespace {
// cosh u - s sinh u and sinh u - s cosh u for s close to 1, as ((1-s) e^u +- (1+s) e^-u) / 2,
// where (1 - s) ~ e^-B keeps the products O(1) for u <= B.
struct HyperPair {
    double ch_minus_s_sh, sh_minus_s_ch;
};
HyperPair hyper(double u, double sigma, double bl) {
    const double oms = (std::sin(bl) - std::cos(bl) - std::exp(-bl)) / (std::sinh(bl) + std::sin(bl));
    const double a = oms * std::exp(u), b = (1.0 + sigma) * std::exp(-u);
    return {0.5 * (a + b), 0.5 * (a - b)};
}
}  // namespace

double ModalBeam::shape(int r, double x) const {
    const auto i = static_cast<std::size_t>(r);
    const double beta = beta_l_[i] / length_, u = beta * x, s = sigma_[i];
    const HyperPair h = hyper(u, s, beta_l_[i]);
    return h.ch_minus_s_sh - std::cos(u) + s * std::sin(u);
}

double ModalBeam::slope(int r, double x) const {
    const auto i = static_cast<std::size_t>(r);
    const double beta = beta_l_[i] / length_, u = beta * x, s = sigma_[i];
    const HyperPair h = hyper(u, s, beta_l_[i]);
    return beta * (h.sh_minus_s_ch + std::sin(u) + s * std::cos(u));
}

// W(x) = int V dx = (sinh u - sin u - s (cosh u + cos u)) / beta
double ModalBeam::w1(int r, double x) const {
    const auto i = static_cast<std::size_t>(r);
    const double beta = beta_l_[i] / length_, u = beta * x, s = sigma_[i];
    const HyperPair h = hyper(u, s, beta_l_[i]);
    return (h.sh_minus_s_ch - std::sin(u) - s * std::cos(u)) / beta;
}

// int W dx = (cosh u + cos u - s (sinh u + sin u)) / beta^2
double ModalBeam::w2(int r, double x) const {
    const auto i = static_cast<std::size_t>(r);
    const double beta = beta_l_[i] / length_, u = beta * x, s = sigma_[i];
    const HyperPair h = hyper(u, s, beta_l_[i]);
    return (h.ch_minus_s_sh + std::cos(u) - s * std::sin(u)) / (beta * beta);
}

double ModalBeam::participation(int r, double a, double b) const { return (w1(r, b) - w1(r, a)) / length_; }

double ModalBeam::moment_participation(int r, double a, double b) const {
    // int_a^b (x - a) V dx = (b - a) W(b) - (W2(b) - W2(a)), by parts.
    return ((b - a) * w1(r, b) - (w2(r, b) - w2(r, a))) / length_;
}

}  // namespace dyntex
