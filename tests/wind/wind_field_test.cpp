// WindField (method.md 3.3): periodicity, statistics, spectrum, spatial correlation,
// determinism, harmonic closed forms and drag (eq. 4).
#include "dyntex/wind/wind_field.hpp"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>
#include <kissfft/kissfft.hh>

#include <cmath>
#include <complex>
#include <thread>
#include <vector>

namespace dyntex {
namespace {

constexpr double kPi = 3.14159265358979323846;

WindParams stochastic(double mean = 3, double ti = 0.3, double L = 2, unsigned long long seed = 1) {
    WindParams p;
    p.kind = WindKind::Stochastic;
    p.mean_speed = mean;
    p.turbulence_intensity = ti;
    p.correlation_length = L;
    p.seed = seed;
    return p;
}

WindField make_ok(const WindParams& p, double T, double ppm) {
    auto r = WindField::make(p, T, ppm);
    if (!r) ADD_FAILURE() << r.error().to_string();
    return std::move(r).value();
}

double mean_of(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / static_cast<double>(v.size());
}

double std_of(const std::vector<double>& v) {
    const double m = mean_of(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size()));
}

double corr(const std::vector<double>& a, const std::vector<double>& b) {
    const double ma = mean_of(a), mb = mean_of(b);
    double sab = 0, saa = 0, sbb = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        sab += (a[i] - ma) * (b[i] - mb);
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
    }
    return sab / std::sqrt(saa * sbb);
}

/// Component c (0 = x, 1 = y) of point i's time series from sample_uniform's layout.
std::vector<double> series(const std::vector<glm::dvec2>& out, std::size_t np, std::size_t i, int c) {
    std::vector<double> s(out.size() / np);
    for (std::size_t j = 0; j < s.size(); ++j) s[j] = out[j * np + i][c];
    return s;
}

TEST(WindField, StochasticIsExactlyPeriodic) {
    const double T = 10;
    WindParams p = stochastic();
    p.direction_deg = 30;
    const WindField w = make_ok(p, T, 300);
    EXPECT_DOUBLE_EQ(w.period(), T);
    for (int i = 0; i < 20; ++i) {
        const glm::dvec2 x(37.0 * i - 200, 1040 - 53.0 * i);
        const double t = 0.731 * i - 3.1;
        const glm::dvec2 u0 = w.velocity(x, t);
        for (int n : {-2, 1, 3, 7}) {
            const glm::dvec2 u1 = w.velocity(x, t + n * T);
            EXPECT_NEAR(u0.x, u1.x, 1e-11) << "point " << i << " shift " << n;
            EXPECT_NEAR(u0.y, u1.y, 1e-11);
        }
    }
}

TEST(WindField, UniformSamplesMatchPointEvaluation) {
    const double T = 8;
    const WindField w = make_ok(stochastic(2.5, 0.4, 1.5, 7), T, 200);
    std::vector<glm::dvec2> pts;
    for (int i = 0; i < 45; ++i) pts.push_back({13.0 * i, 500.0 - 7.0 * i});  // more than one block
    const int n = 96;
    std::vector<glm::dvec2> out;
    w.sample_uniform(pts, n, out);
    ASSERT_EQ(out.size(), pts.size() * n);
    for (int j = 0; j < n; j += 5)
        for (std::size_t i = 0; i < pts.size(); i += 4) {
            const glm::dvec2 u = w.velocity(pts[i], j * T / n);
            EXPECT_NEAR(out[j * pts.size() + i].x, u.x, 1e-10);
            EXPECT_NEAR(out[j * pts.size() + i].y, u.y, 1e-10);
        }
}

TEST(WindField, LongSampleMeanAndStdMatchRequest) {
    // A long loop (many harmonics) sampled at points far apart compared with L; the statistics of
    // the pooled sample (a few independent points of one realisation) must match the request.
    const double T = 1000, mean = 4, ti = 0.25, spread_deg = 12, L = 2, ppm = 100;
    const double sigma_v = mean * std::tan(spread_deg * kPi / 180);
    for (unsigned long long seed : {1ull, 2ull, 3ull}) {
        WindParams p = stochastic(mean, ti, L, seed);
        p.direction_deg = 0;  // longitudinal = x, lateral = y
        p.direction_spread_deg = spread_deg;
        p.max_frequency_hz = 2;
        const WindField w = make_ok(p, T, ppm);
        std::vector<glm::dvec2> pts;
        for (int i = 0; i < 6; ++i) pts.push_back({i * 20 * L * ppm, 0.3 * i * 20 * L * ppm});
        std::vector<glm::dvec2> out;
        w.sample_uniform(pts, 4096, out);
        std::vector<double> u, v;
        for (const auto& x : out) u.push_back(x.x), v.push_back(x.y);
        EXPECT_NEAR(mean_of(u), mean, 0.05 * mean) << "seed " << seed;
        EXPECT_NEAR(std_of(u), ti * mean, 0.05 * ti * mean) << "seed " << seed;
        EXPECT_NEAR(mean_of(v), 0, 0.05 * mean) << "seed " << seed;
        EXPECT_NEAR(std_of(v), sigma_v, 0.05 * sigma_v) << "seed " << seed;
        // Each point alone is one finite realisation: close, but not to 5 %.
        for (std::size_t i = 0; i < pts.size(); ++i)
            EXPECT_NEAR(std_of(series(out, pts.size(), i, 0)), ti * mean, 0.12 * ti * mean) << "point " << i;
    }
}

/// Least-squares slope of log P against log f over harmonics whose f is in [f_lo, f_hi].
double fitted_slope(const std::vector<double>& P, double T, double f_lo, double f_hi) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    for (std::size_t k = 1; k < P.size(); ++k) {
        const double f = k / T;
        if (f < f_lo || f > f_hi) continue;
        const double x = std::log(f), y = std::log(P[k]);
        sx += x, sy += y, sxx += x * x, sxy += x * y, ++n;
    }
    return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

/// Periodogram of the x component averaged over the points (a forward FFT of the samples).
std::vector<double> mean_periodogram(const WindField& w, const std::vector<glm::dvec2>& pts, int n) {
    std::vector<glm::dvec2> out;
    w.sample_uniform(pts, n, out);
    const kissfft<double> fft(n, false);
    std::vector<std::complex<double>> in(n), spec(n);
    std::vector<double> P(n / 2, 0.0);
    for (std::size_t i = 0; i < pts.size(); ++i) {
        const auto u = series(out, pts.size(), i, 0);
        for (int j = 0; j < n; ++j) in[j] = u[j];
        fft.transform(in.data(), spec.data());
        for (int k = 0; k < n / 2; ++k) P[k] += std::norm(spec[k]) / pts.size();
    }
    return P;
}

TEST(WindField, KaimalSpectrumHasMinusFiveThirdsSlopeAboveCutoff) {
    const double T = 200, fc = 0.2, ppm = 100;
    WindParams p = stochastic(3, 0.3, 1, 11);
    p.spectrum = WindSpectrum::Kaimal;
    p.cutoff_hz = fc;
    p.max_frequency_hz = 6;
    const WindField w = make_ok(p, T, ppm);
    std::vector<glm::dvec2> pts;
    for (int i = 0; i < 16; ++i) pts.push_back({(i % 4) * 30 * ppm, (i / 4) * 30 * ppm});
    const auto P = mean_periodogram(w, pts, 4096);
    const double slope = fitted_slope(P, T, fc, 10 * fc);
    EXPECT_NEAR(slope, -5.0 / 3.0, 0.15);
    // Flat below the cut-off.
    EXPECT_NEAR(fitted_slope(P, T, 0.01, fc), 0.0, 0.3);
    // Nothing above max_hz.
    const double total = [&] { double s = 0; for (double v : P) s += v; return s; }();
    for (std::size_t k = static_cast<std::size_t>(6 * T) + 1; k < P.size(); ++k) EXPECT_LT(P[k], 1e-20 * total);
}

TEST(WindField, BandLimitedSpectrumStaysInItsBand) {
    const double T = 100;
    WindParams p = stochastic(2, 0.2, 3, 5);
    p.spectrum = WindSpectrum::BandLimited;
    p.band_low_hz = 0.3;
    p.band_high_hz = 0.8;
    const WindField w = make_ok(p, T, 100);
    const auto P = mean_periodogram(w, {{0, 0}, {1000, 0}, {0, 1000}, {1000, 1000}}, 1024);
    double in = 0, out = 0;
    for (std::size_t k = 1; k < P.size(); ++k) ((k / T >= 0.3 - 1e-9 && k / T <= 0.8 + 1e-9) ? in : out) += P[k];
    EXPECT_GT(in, 0);
    EXPECT_LT(out, 1e-20 * in);
}

TEST(WindField, CorrelationFallsWithDistanceAsTheLengthSays) {
    const double T = 500, L = 2, ppm = 100;
    for (unsigned long long seed = 1; seed <= 4; ++seed) {
        WindParams p = stochastic(3, 0.3, L, seed);
        p.max_frequency_hz = 2;
        const WindField w = make_ok(p, T, ppm);
        for (int dir = 0; dir < 4; ++dir) {
            const double a = dir * kPi / 4 + 0.1 * seed;
            const glm::dvec2 e(std::cos(a), std::sin(a)), base(500.0 * dir, -300.0 * seed);
            const std::vector<glm::dvec2> pts = {base, base + 0.1 * L * ppm * e, base + L * ppm * e,
                                                 base + 3 * L * ppm * e};
            std::vector<glm::dvec2> out;
            w.sample_uniform(pts, 2048, out);
            for (int c = 0; c < 2; ++c) {
                const auto s0 = series(out, 4, 0, c);
                const double near = corr(s0, series(out, 4, 1, c));
                const double at_L = corr(s0, series(out, 4, 2, c));
                const double far = corr(s0, series(out, 4, 3, c));
                EXPECT_GE(near, 0.8) << "seed " << seed << " dir " << dir << " comp " << c;
                EXPECT_LE(far, 0.3) << "seed " << seed << " dir " << dir << " comp " << c;
                // rho(L) = 1/e for the Gaussian correlation used.
                EXPECT_NEAR(at_L, std::exp(-1.0), 0.2) << "seed " << seed << " dir " << dir << " comp " << c;
            }
        }
    }
}

TEST(WindField, SeedDeterminesTheFieldAndThreadsDoNot) {
    std::vector<glm::dvec2> pts;
    for (int i = 0; i < 100; ++i) pts.push_back({19.0 * i, 1080 - 11.0 * i});
    std::vector<glm::dvec2> a, b, c;
    make_ok(stochastic(3, 0.3, 2, 42), 10, 300).sample_uniform(pts, 240, a);
    make_ok(stochastic(3, 0.3, 2, 42), 10, 300).sample_uniform(pts, 240, b);
    make_ok(stochastic(3, 0.3, 2, 43), 10, 300).sample_uniform(pts, 240, c);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        ASSERT_EQ(a[i].x, b[i].x);
        ASSERT_EQ(a[i].y, b[i].y);
    }
    double diff = 0;
    for (std::size_t i = 0; i < a.size(); ++i) diff += std::abs(a[i].x - c[i].x) + std::abs(a[i].y - c[i].y);
    EXPECT_GT(diff / a.size(), 0.05);

    // Split the points over threads (any split, any thread count): bit-identical to one call.
    const WindField w = make_ok(stochastic(3, 0.3, 2, 42), 10, 300);
    for (int nthreads : {2, 3, 7}) {
        std::vector<std::vector<glm::dvec2>> parts(nthreads), outs(nthreads);
        for (std::size_t i = 0; i < pts.size(); ++i) parts[i % nthreads].push_back(pts[i]);
        std::vector<std::thread> th;
        for (int k = 0; k < nthreads; ++k) th.emplace_back([&, k] { w.sample_uniform(parts[k], 240, outs[k]); });
        for (auto& t : th) t.join();
        for (std::size_t i = 0; i < pts.size(); ++i) {
            const std::size_t k = i % nthreads, ii = i / nthreads, nk = parts[k].size();
            for (int j = 0; j < 240; ++j) {
                ASSERT_EQ(outs[k][j * nk + ii].x, a[j * pts.size() + i].x) << nthreads << " threads";
                ASSERT_EQ(outs[k][j * nk + ii].y, a[j * pts.size() + i].y);
            }
        }
    }
}

TEST(WindField, HarmonicWindReproducesItsSinusoids) {
    const double T = 5, ppm = 250;
    WindParams p;
    p.kind = WindKind::Harmonic;
    p.mean_speed = 2;
    p.direction_deg = 20;
    p.harmonics = {{1, 0.5, 0.3, 0}, {3, 0.25, -1.2, 90}, {7, 0.1, 2.0, 200}};
    for (double c : {0.0, 1.5}) {
        p.travel_speed = c;
        const WindField w = make_ok(p, T, ppm);
        const glm::dvec2 d0(std::cos(20 * kPi / 180), std::sin(20 * kPi / 180));
        auto expected = [&](glm::dvec2 x, double t) {
            glm::dvec2 u = p.mean_speed * d0;
            const double s = c > 0 ? glm::dot(x / ppm, d0) / c : 0;
            for (const auto& h : p.harmonics) {
                const double a = h.direction_deg * kPi / 180;
                u += h.amplitude * std::cos(2 * kPi * h.k * (t - s) / T + h.phase) * glm::dvec2(std::cos(a), std::sin(a));
            }
            return u;
        };
        std::vector<glm::dvec2> pts = {{0, 0}, {400, 300}, {-1200, 80}, {3000, 2000}};
        for (const auto& x : pts)
            for (double t : {0.0, 0.37, 1.9, 4.99, 12.3}) {
                const glm::dvec2 u = w.velocity(x, t), e = expected(x, t);
                EXPECT_NEAR(u.x, e.x, 1e-12);
                EXPECT_NEAR(u.y, e.y, 1e-12);
            }
        // 12 samples per loop: harmonic 7 aliases, the samples must still be exact.
        std::vector<glm::dvec2> out;
        w.sample_uniform(pts, 12, out);
        for (int j = 0; j < 12; ++j)
            for (std::size_t i = 0; i < pts.size(); ++i) {
                const glm::dvec2 e = expected(pts[i], j * T / 12);
                EXPECT_NEAR(out[j * pts.size() + i].x, e.x, 1e-12);
                EXPECT_NEAR(out[j * pts.size() + i].y, e.y, 1e-12);
            }
    }
}

TEST(WindField, NoneIsStill) {
    WindParams p;
    p.kind = WindKind::None;
    const WindField w = make_ok(p, 10, 300);
    const glm::dvec2 u = w.velocity({10, 10}, 3);
    EXPECT_EQ(u.x, 0);
    EXPECT_EQ(u.y, 0);
}

RigData one_bone(glm::dvec2 from, glm::dvec2 to) {
    RigData rig;
    rig.nodes = {{"a", from, true}, {"b", to, false}};
    rig.bones.push_back(Bone{"b0", 0, 1, 0, 0, {}});
    return rig;
}

TEST(BoneDrag, SignAndMagnitudeAtKnownAngles) {
    const double rho = 1.2, U = 3, T = 10;
    WindParams p;
    p.kind = WindKind::Harmonic;
    p.mean_speed = U;
    p.direction_deg = 0;  // blows towards +x
    const WindField w = make_ok(p, T, 300);
    // Upright bone (image y down): d = (0, -1), n = (1, 0): wind along +x pushes with +1/2 rho U^2.
    auto q = bone_drag_per_cd(w, one_bone({100, 1000}, {100, 900}), 4, rho);
    ASSERT_EQ(q.size(), 4u);
    for (double v : q) EXPECT_NEAR(v, 0.5 * rho * U * U, 1e-12);
    // Hanging bone: n = (-1, 0), the same wind gives the opposite sign.
    q = bone_drag_per_cd(w, one_bone({100, 900}, {100, 1000}), 4, rho);
    for (double v : q) EXPECT_NEAR(v, -0.5 * rho * U * U, 1e-12);
    // Bone at angle alpha: d = (cos a, sin a), n = (-sin a, cos a), U_n = -U sin a.
    for (double deg : {-60.0, -30.0, 0.0, 45.0, 110.0}) {
        const double a = deg * kPi / 180;
        q = bone_drag_per_cd(w, one_bone({0, 0}, {50 * std::cos(a), 50 * std::sin(a)}), 3, rho);
        const double un = -U * std::sin(a);
        for (double v : q) EXPECT_NEAR(v, 0.5 * rho * un * std::abs(un), 1e-12) << deg << " deg";
    }
}

TEST(BoneDrag, FollowsAHarmonicWindOverTheLoop) {
    const double rho = 1.2, T = 4;
    WindParams p;
    p.kind = WindKind::Harmonic;
    p.mean_speed = 0.5;
    p.harmonics = {{2, 1.5, 0.4, 0}};  // reverses direction during the loop
    const WindField w = make_ok(p, T, 300);
    RigData rig = one_bone({0, 0}, {0, -100});  // upright, n = (1, 0)
    rig.nodes.push_back({"c", {0, -200}, false});
    rig.bones.push_back(Bone{"b1", 1, 2, 0, 0, {}});
    const int n = 32;
    const auto q = bone_drag_per_cd(w, rig, n, rho);
    ASSERT_EQ(q.size(), 2u * n);
    for (int b = 0; b < 2; ++b)
        for (int j = 0; j < n; ++j) {
            const double un = 0.5 + 1.5 * std::cos(2 * kPi * 2 * j / n + 0.4);
            EXPECT_NEAR(q[b * n + j], 0.5 * rho * un * std::abs(un), 1e-12);
        }
}

TEST(WindField, RejectsInvalidParameters) {
    auto err = [](const WindParams& p, double T = 10, double ppm = 300) {
        auto r = WindField::make(p, T, ppm);
        return r ? std::string() : r.error().where;
    };
    WindParams p = stochastic();
    EXPECT_EQ(err(p), "");
    EXPECT_EQ(err(p, 0), "/loop/period");
    EXPECT_EQ(err(p, -1), "/loop/period");
    EXPECT_EQ(err(p, 10, 0), "/scale/pixels_per_metre");
    p.mean_speed = -1;
    EXPECT_EQ(err(p), "/wind/mean_speed");
    p = stochastic();
    p.turbulence_intensity = -0.1;
    EXPECT_EQ(err(p), "/wind/turbulence");
    p = stochastic();
    p.correlation_length = 0;
    EXPECT_EQ(err(p), "/wind/correlation_length");
    p = stochastic();
    p.spectrum = WindSpectrum::BandLimited;
    p.band_low_hz = 0.31, p.band_high_hz = 0.39;  // no multiple of 1/10 Hz inside
    EXPECT_EQ(err(p), "/wind/spectrum");
    p = stochastic();
    p.max_frequency_hz = 0.05;  // below 1/T
    EXPECT_EQ(err(p), "/wind/spectrum/max_hz");
    EXPECT_NE(WindField::make(p, 10, 300).error().message.find("max_hz 0.05 Hz is below the loop's lowest frequency 1/T = 0.1 Hz"),
              std::string::npos)
        << WindField::make(p, 10, 300).error().message;
    // max_hz x T past int's range wrapped the harmonic count negative: "1e15 Hz is below 0.1 Hz".
    p.max_frequency_hz = 1e15;
    EXPECT_EQ(err(p), "/wind/spectrum/max_hz");
    EXPECT_NE(WindField::make(p, 10, 300).error().message.find("asks for 1e+16 harmonics"), std::string::npos)
        << WindField::make(p, 10, 300).error().message;
    p = WindParams{};
    p.kind = WindKind::Harmonic;
    p.harmonics = {{0, 1, 0, 0}};
    EXPECT_EQ(err(p), "/wind/harmonics/0/k");
    p.harmonics = {{1, 1, 0, 0}};
    p.travel_speed = -2;
    EXPECT_EQ(err(p), "/wind/travel_speed");
}

}  // namespace
}  // namespace dyntex
