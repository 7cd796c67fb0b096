#include "dyntex/plant/periodic.hpp"

#include <algorithm>
#include <cmath>

namespace dyntex {

namespace {

using Mat4 = std::array<double, 16>;

Mat4 mul(const Mat4& a, const Mat4& b) {
    Mat4 c{};
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 4; ++k) {
            const double aik = a[i * 4 + k];
            for (int j = 0; j < 4; ++j) c[i * 4 + j] += aik * b[k * 4 + j];
        }
    return c;
}

// exp(A) by scaling and squaring with a Taylor series: the matrix is tiny and built once per mode.
Mat4 expm(Mat4 a) {
    double norm = 0;
    for (int i = 0; i < 4; ++i) {
        double row = 0;
        for (int j = 0; j < 4; ++j) row += std::abs(a[i * 4 + j]);
        norm = std::max(norm, row);
    }
    int squarings = 0;
    if (norm > 0.5) squarings = static_cast<int>(std::ceil(std::log2(norm / 0.5)));
    const double scale = std::ldexp(1.0, -squarings);
    for (double& v : a) v *= scale;
    Mat4 result{}, term{};
    for (int i = 0; i < 4; ++i) result[i * 5] = term[i * 5] = 1.0;
    for (int k = 1; k <= 18; ++k) {
        term = mul(term, a);
        for (double& v : term) v /= k;
        for (int i = 0; i < 16; ++i) result[i] += term[i];
    }
    for (int s = 0; s < squarings; ++s) result = mul(result, result);
    return result;
}

}  // namespace

ModalStepper::ModalStepper(double omega, double c, double h) : h_(h) {
    // Augmented state (q, q', f, f') with f'' = 0: exp of its generator over h gives Phi and
    // the exact response to a force linear in the step.
    const double w2 = omega * omega;
    Mat4 m{};
    m[0 * 4 + 1] = 1;
    m[1 * 4 + 0] = -w2;
    m[1 * 4 + 1] = -c * w2;
    m[1 * 4 + 2] = 1;
    m[2 * 4 + 3] = 1;
    for (double& v : m) v *= h;
    const Mat4 e = expm(m);
    phi_ = {e[0], e[1], e[4], e[5]};
    // x(h) = Phi x + E[:,2] f0 + E[:,3] f'(0), and f'(0) = (f1 - f0)/h.
    ga_ = {e[2], e[6]};
    gb_ = {e[3], e[7]};
}

void ModalStepper::step(std::array<double, 2>& x, double f0, double f1) const {
    const double slope = (f1 - f0) / h_;
    const double q = phi_[0] * x[0] + phi_[1] * x[1] + ga_[0] * f0 + gb_[0] * slope;
    const double v = phi_[2] * x[0] + phi_[3] * x[1] + ga_[1] * f0 + gb_[1] * slope;
    x = {q, v};
}

void ModalStepper::free_step(std::array<double, 2>& x) const {
    x = {phi_[0] * x[0] + phi_[1] * x[1], phi_[2] * x[0] + phi_[3] * x[1]};
}

void superposition_periodic(double omega, double c, double period, const std::vector<double>& f,
                            std::vector<double>& q, std::vector<double>& qdot) {
    const std::size_t n = f.size();
    q.assign(n, 0.0);
    qdot.assign(n, 0.0);
    if (n == 0) return;
    const ModalStepper st(omega, c, period / static_cast<double>(n));
    // p(t): response to f_T (f on one period, then nothing), from rest.
    std::array<double, 2> x{0, 0};
    for (std::size_t j = 0; j < n; ++j) {
        q[j] = x[0];
        qdot[j] = x[1];
        st.step(x, f[j], f[(j + 1) % n]);
    }
    // eq. (5): q(t) = sum_n p(t + nT); past the first period p is the free decay from x.
    double peak = 0;
    for (double v : q) peak = std::max(peak, std::abs(v));
    const int literal_copies = 16;
    for (int copy = 0; copy < literal_copies; ++copy) {
        if (std::abs(x[0]) + std::abs(x[1]) * period <= 1e-17 * peak) return;
        for (std::size_t j = 0; j < n; ++j) {
            q[j] += x[0];
            qdot[j] += x[1];
            st.free_step(x);
        }
    }
    // Remainder sum_{m>=0} Phi_T^m x = (I - Phi_T)^-1 x, Phi_T = Phi^n, then one free period.
    std::array<double, 4> pt{1, 0, 0, 1}, base = st.phi();
    auto mul2 = [](const std::array<double, 4>& a, const std::array<double, 4>& b) {
        return std::array<double, 4>{a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
                                     a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3]};
    };
    for (std::size_t e = n; e > 0; e >>= 1) {
        if (e & 1) pt = mul2(pt, base);
        base = mul2(base, base);
    }
    const double a = 1 - pt[0], b = -pt[1], cc = -pt[2], d = 1 - pt[3];
    const double det = a * d - b * cc;
    std::array<double, 2> y{(d * x[0] - b * x[1]) / det, (-cc * x[0] + a * x[1]) / det};
    for (std::size_t j = 0; j < n; ++j) {
        q[j] += y[0];
        qdot[j] += y[1];
        st.free_step(y);
    }
}

}  // namespace dyntex
