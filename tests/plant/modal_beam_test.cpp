// Closed forms of the clamped-free beam (method.md 3.1) and of eqs (2), (10), (12).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "dyntex/core/pose.hpp"
#include "dyntex/plant/modal_beam.hpp"
#include "dyntex/plant/periodic.hpp"
#include "dyntex/plant/plant.hpp"
#include "plant_rigs.hpp"

using namespace dyntex;

TEST(ModalBeam, BetaLMatchesTable) {
    EXPECT_NEAR(clamped_free_beta_l(1), 1.875104, 1e-6);
    EXPECT_NEAR(clamped_free_beta_l(2), 4.694091, 1e-6);
    EXPECT_NEAR(clamped_free_beta_l(3), 7.854757, 1e-6);
    EXPECT_NEAR(clamped_free_beta_l(4), 10.995541, 1e-6);
    for (int r = 1; r <= 12; ++r) {
        const double b = clamped_free_beta_l(r);
        EXPECT_NEAR(std::cos(b) * std::cosh(b), -1.0, 1e-9 * std::cosh(b));
    }
}

TEST(ModalBeam, ShapeNormalisationAndTip) {
    const double L = 1.7;
    const ModalBeam beam(L, 3.0, 0.01, 8);
    for (int r = 0; r < 8; ++r) {
        // int V^2 dx = L by Simpson; |V(L)| = 2; V(0) = V'(0) = 0; sum of bone participations
        // equals the whole-branch one.
        const int n = 4000;
        double s = 0;
        for (int i = 0; i <= n; ++i) {
            const double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
            const double v = beam.shape(r, L * i / n);
            s += w * v * v;
        }
        s *= L / n / 3;
        EXPECT_NEAR(s, L, 1e-7 * L) << "mode " << r;
        EXPECT_NEAR(std::abs(beam.shape(r, L)), 2.0, 1e-9);
        EXPECT_NEAR(beam.shape(r, 0), 0.0, 1e-12);
        EXPECT_NEAR(beam.slope(r, 0), 0.0, 1e-9);
        EXPECT_NEAR(beam.participation(r, 0, 0.4) + beam.participation(r, 0.4, L), beam.participation(r, 0, L), 1e-12);
        // numeric slope
        const double x = 0.63 * L, h = 1e-6;
        EXPECT_NEAR(beam.slope(r, x), (beam.shape(r, x + h) - beam.shape(r, x - h)) / (2 * h), 1e-5 * (r + 1) * (r + 1));
    }
    // Uniform-load participation 2 sigma_r / (beta_r L) (method.md 3.1) for mode 1.
    const double b1 = clamped_free_beta_l(1);
    const double sigma1 = (std::cosh(b1) + std::cos(b1)) / (std::sinh(b1) + std::sin(b1));
    EXPECT_NEAR(beam.participation(0, 0, L), 2 * sigma1 / b1, 1e-12);
}

TEST(ModalBeam, StaticUniformLoadTipWithin0p1Percent) {
    // Four modes under a uniform static load g (per unit mass): tip = g L^4 / (8 EI/(rho A)).
    const double L = 2.3, EI = 7.5, g = 0.9;
    const ModalBeam beam(L, EI, 0.0, 4);
    double tip = 0;
    for (int r = 0; r < 4; ++r) tip += beam.shape(r, L) * g * beam.participation(r, 0, L) / std::pow(beam.omega(r), 2);
    const double exact = g * std::pow(L, 4) / (8 * EI);
    EXPECT_LT(std::abs(tip / exact - 1), 1e-3);
    EXPECT_LT(std::abs(tip / exact - 1), 1e-4);  // method.md: four modes reach about 0.005 %
}

TEST(ModalBeam, StaticUniformLoadThroughThePipeline) {
    // A straight 20-bone branch under a constant drag: the tip node's displacement (px) from the
    // whole solver (pose by bone rotations) matches q L^4 / 8EI within 0.1 %, small deflection.
    const RigData rig = test::single_branch(20, 600, 1.0, 2.0, 0.002);
    const double ppm = 300, rho = 1.2, U = 3;
    const int N = 16;
    std::vector<double> drag(rig.bones.size() * N);
    for (std::size_t b = 0; b < rig.bones.size(); ++b)
        for (int j = 0; j < N; ++j) drag[b * N + j] = 0.5 * rho * U * U;  // bones point up: n = +x
    auto loop = solve_plant_loop(rig, drag, N, 10, ppm, U, rho, PlantOptions{});
    ASSERT_TRUE(loop.is_ok()) << loop.error().to_string();
    Pose pose = Pose::rest(rig);
    for (std::size_t b = 0; b < rig.bones.size(); ++b) pose.bone_angle[b] = loop->bone_angle[b * N];
    const auto pos = node_positions(rig, pose);
    const auto branches = extract_branches(rig);
    const auto gc = group_constants(rig, branches, ppm, U, rho);
    const double L = 2.0, load = gc[0].drag * 0.5 * rho * U * U;
    const double exact_px = load * std::pow(L, 4) / (8 * gc[0].stiffness) * ppm;
    const int tip = rig.bones.back().to;
    EXPECT_LT(std::abs((pos[tip].x - rig.nodes[tip].pos.x) / exact_px - 1), 1e-3);
    // A0 meaning: the mode-1 static tip is A0 l; mode 1 alone overshoots the exact static tip by
    // 2 K_1 8 / (beta_1 L)^4 = 1.0134.
    const double b1 = clamped_free_beta_l(1);
    const double k1 = 2 * (std::cosh(b1) + std::cos(b1)) / (std::sinh(b1) + std::sin(b1)) / b1;
    EXPECT_NEAR(exact_px / ppm / L, 0.002 / (2 * k1 * 8 / std::pow(b1, 4)), 1e-9);
}

TEST(ModalBeam, GroupConstantsReproduceF0AndTau0) {
    const RigData rig = test::single_branch(10, 450, 1.3, 2.5, 0.05);
    const auto branches = extract_branches(rig);
    ASSERT_EQ(branches.size(), 1u);
    const auto gc = group_constants(rig, branches, 300, 3, 1.2);
    const ModalBeam beam(1.5, gc[0].stiffness, gc[0].damping_c, 4);
    EXPECT_NEAR(beam.omega(0), 2 * std::numbers::pi * 1.3, 1e-9);
    EXPECT_NEAR(beam.omega(1) / beam.omega(0), std::pow(4.694091 / 1.875104, 2), 1e-5);
}

TEST(Dynamics, FreeDecayTimeConstantIsTau0) {
    const double f0 = 1.1, tau0 = 2.5;
    const RigData rig = test::single_branch(10, 450, f0, tau0, 0.05);
    const auto gc = group_constants(rig, extract_branches(rig), 300, 3, 1.2);
    const ModalBeam beam(1.5, gc[0].stiffness, gc[0].damping_c, 4);
    // Free vibration of mode 1 with the exact stepper; fit ln(peak) against time.
    const double h = 1e-3;
    const ModalStepper st(beam.omega(0), beam.damping(), h);
    std::array<double, 2> x{1, 0};
    double prev2 = 0, prev1 = 1;
    std::vector<std::pair<double, double>> peaks;
    for (int i = 1; i < 12000; ++i) {
        st.step(x, 0, 0);
        if (prev1 > prev2 && prev1 > x[0] && prev1 > 0) peaks.push_back({(i - 1) * h, std::log(prev1)});
        prev2 = prev1;
        prev1 = x[0];
    }
    ASSERT_GE(peaks.size(), 5u);
    const double slope = (peaks.back().second - peaks.front().second) / (peaks.back().first - peaks.front().first);
    EXPECT_NEAR(-1 / slope / tau0, 1.0, 0.02);
}

TEST(Dynamics, HarmonicWindResonatesAtF0) {
    // Sweep a harmonic wind over 0.9..1.1 f0 (T = 200 s: 0.005 Hz steps); the tip amplitude of
    // the representative branch peaks at f0 (damped peak: f0 sqrt(1 - 2 zeta^2)).
    const double f0 = 1.0, tau0 = 3.0, T = 200, ppm = 300;
    const RigData rig = test::single_branch(10, 450, f0, tau0, 0.05);
    const int N = 512;
    const int tip = rig.bones.back().to;
    std::vector<double> amp;
    std::vector<int> ks;
    for (int k = 180; k <= 220; ++k) {
        // drag of a gust riding on a mean wind, mean removed: a pure harmonic load
        std::vector<double> drag(rig.bones.size() * N);
        for (std::size_t b = 0; b < rig.bones.size(); ++b)
            for (int j = 0; j < N; ++j) drag[b * N + j] = 0.3 * std::cos(2 * std::numbers::pi * k * j / N);
        auto loop = solve_plant_loop(rig, drag, N, T, ppm, 3, 1.2, PlantOptions{});
        ASSERT_TRUE(loop.is_ok());
        double lo = 1e300, hi = -1e300;
        for (int j = 0; j < N; ++j) {
            Pose p = Pose::rest(rig);
            for (std::size_t b = 0; b < rig.bones.size(); ++b) p.bone_angle[b] = loop->bone_angle[b * N + j];
            const double xt = node_positions(rig, p)[tip].x;
            lo = std::min(lo, xt);
            hi = std::max(hi, xt);
        }
        amp.push_back(hi - lo);
        ks.push_back(k);
    }
    const auto it = std::max_element(amp.begin(), amp.end());
    const auto i = static_cast<std::size_t>(it - amp.begin());
    ASSERT_GT(i, 0u);
    ASSERT_LT(i + 1, amp.size());
    // parabolic peak interpolation
    const double a = amp[i - 1], b = amp[i], c = amp[i + 1];
    const double k_peak = ks[i] + 0.5 * (a - c) / (a - 2 * b + c);
    EXPECT_NEAR(k_peak / T / f0, 1.0, 0.02);
}

TEST(Dynamics, SuperpositionEqualsSpectralForOneMode) {
    // eq. (5) against the closed-form transfer function, for a soft and a very stiff mode.
    const double T = 5;
    const int n = 400;
    for (double w : {3.0, 2000.0}) {
        const double c = 0.02;
        std::vector<double> f(n), q, qd;
        for (int j = 0; j < n; ++j) f[j] = std::cos(2 * std::numbers::pi * 3 * j / n + 0.4);
        superposition_periodic(w, c, T, f, q, qd);
        const std::complex<double> H = modal_transfer(w, c, 2 * std::numbers::pi * 3 / T);
        double worst = 0, scale = std::abs(H);
        for (int j = 0; j < n; ++j) {
            const double exact = (H * std::exp(std::complex<double>(0, 2 * std::numbers::pi * 3 * j / n + 0.4))).real();
            worst = std::max(worst, std::abs(q[j] - exact));
        }
        // linear force between samples: error O((w_k h)^2) relative
        EXPECT_LT(worst / scale, 5e-4) << "omega " << w;
    }
}
